//! The loop stepped by hand (as Python does) against the whole run, and external commands.
use dfmav_log::messages::State as StateMessage;
use dfmav_model::{Input, Params};
use dfmav_sim::{Controller, Recorder, SimError, SimEvent, Simulation, TickSample};

/// Every tick's message and every event, as recorded.
#[derive(Default)]
struct Tape {
    params: Option<Params<f64>>,
    ticks: Vec<StateMessage>,
    events: Vec<SimEvent>,
}

impl Recorder for Tape {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), SimError> {
        let params = self.params.unwrap_or_else(Params::paper);
        self.ticks.push(StateMessage::of(sample, &params));
        Ok(())
    }
    fn event(&mut self, event: &SimEvent) -> Result<(), SimError> {
        self.events.push(*event);
        Ok(())
    }
}

fn scenario(name: &str) -> dfmav_scenario::Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name);
    dfmav_scenario::load(&path).unwrap()
}

#[test]
fn stepping_reproduces_run_exactly() {
    for name in ["paper_dock_undock.toml", "gusty_dock.toml"] {
        let scenario = scenario(name);
        let params = Some(scenario.config.truth);
        let mut whole = Tape {
            params,
            ..Tape::default()
        };
        let outcome = Simulation::new(scenario.config.clone())
            .unwrap()
            .run(&mut whole)
            .unwrap();
        let mut stepped = Tape {
            params,
            ..Tape::default()
        };
        let mut simulation = Simulation::new(scenario.config.clone()).unwrap();
        let mut periods = 0_i64;
        let stepped_outcome = loop {
            let before = simulation.time_nanos();
            // Sensing first (as a Python controller does) must not change the run.
            let frame = simulation.sense().unwrap();
            assert_eq!(frame.time_nanos, before);
            assert_eq!(
                simulation.sense(),
                Some(frame),
                "sensing twice draws no noise"
            );
            periods += 1;
            if let Some(outcome) = simulation.step(Controller::Builtin, &mut stepped).unwrap() {
                break outcome;
            }
            assert_eq!(simulation.time_nanos(), before + scenario.config.tick_nanos);
        };
        assert_eq!(outcome, stepped_outcome, "{name}");
        assert_eq!(whole.ticks, stepped.ticks, "{name}");
        assert_eq!(whole.events, stepped.events, "{name}");
        assert_eq!(periods as usize, whole.ticks.len());
        // A finished simulation reports the same outcome and records nothing more.
        let recorded = stepped.ticks.len();
        assert_eq!(
            simulation.step(Controller::Builtin, &mut stepped).unwrap(),
            Some(outcome)
        );
        assert_eq!(simulation.sense(), None);
        assert_eq!(stepped.ticks.len(), recorded);
    }
}

#[test]
fn an_external_controller_drives_the_actuators() {
    let scenario = scenario("hover.toml");
    let mut simulation = Simulation::new(scenario.config.clone()).unwrap();
    let mut tape = Tape::default();
    let command = Input {
        thrust: 100.0,
        flap: 0.0,
    };
    simulation
        .step(Controller::External(command), &mut tape)
        .unwrap();
    let first = tape.ticks.first().unwrap();
    assert_eq!(first.thrust_cmd, 100.0);
    // Saturated to the box by the actuators.
    assert_eq!(
        f64::from(first.thrust),
        scenario.config.truth.thrust_max as f32 as f64
    );
    simulation
        .step(Controller::External(command), &mut tape)
        .unwrap();
    let second = tape.ticks.get(1).unwrap();
    assert!(second.zdot > 0.0, "full thrust climbs");
}

/// A flight computer at the other end of a link that commands `command` at every evaluation.
struct Commanding(Input<f64>);

impl dfmav_sim::RemoteComputer for Commanding {
    fn evaluate(
        &mut self,
        frame: &dfmav_control::SensorFrame<f64>,
        _interrupt: bool,
    ) -> Result<dfmav_control::Telemetry<f64>, dfmav_sim::LinkFailure> {
        Ok(dfmav_control::Telemetry {
            time_nanos: frame.time_nanos,
            command: self.0,
            ..dfmav_control::Telemetry::default()
        })
    }
    fn drain_events(&mut self, _into: &mut Vec<dfmav_sim::LinkEvent>) {}
    fn stats(&self) -> dfmav_sim::LinkStats {
        dfmav_sim::LinkStats::default()
    }
    fn close(&mut self) {}
}

#[test]
fn a_remote_flight_computer_commanding_nan_or_outside_the_box_ends_the_run_failed() {
    // Issue 18, item 12: a broken or hostile flight computer across a link.
    let scenario = scenario("hover.toml");
    let p = scenario.config.truth;
    for (thrust, flap) in [
        (f64::NAN, 0.0),
        (p.thrust_max * 2.0, 0.0),
        (p.thrust_min - 1.0, 0.0),
        (p.thrust_max, f64::INFINITY),
        (p.thrust_max, p.flap_max * 1.01),
    ] {
        let command = Input { thrust, flap };
        let mut summary = dfmav_sim::SummaryBuilder::new(scenario.phase_names.clone());
        let outcome = Simulation::new(scenario.config.clone())
            .unwrap()
            .with_remote(Box::new(Commanding(command)))
            .run(&mut summary)
            .unwrap();
        assert_eq!(
            outcome.termination,
            dfmav_sim::Termination::Link(dfmav_sim::LinkFailure::InvalidCommand),
            "{command:?}"
        );
        assert_eq!(outcome.termination.name(), "invalid_command");
        let summary = summary.finish(&outcome);
        assert!(!summary.succeeded());
        assert!(
            summary.final_state.z.is_finite() && outcome.end_time < 0.01,
            "{outcome:?}"
        );
    }
    // A command at the box's corners flies.
    let command = Input {
        thrust: p.thrust_max,
        flap: -p.flap_max,
    };
    let mut simulation = Simulation::new(scenario.config.clone())
        .unwrap()
        .with_remote(Box::new(Commanding(command)));
    let mut tape = Tape::default();
    assert_eq!(
        simulation.step(Controller::Builtin, &mut tape).unwrap(),
        None
    );
}
