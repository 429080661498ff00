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
        let params = Some(scenario.config.params);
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
        scenario.config.params.thrust_max as f32 as f64
    );
    simulation
        .step(Controller::External(command), &mut tape)
        .unwrap();
    let second = tape.ticks.get(1).unwrap();
    assert!(second.zdot > 0.0, "full thrust climbs");
}
