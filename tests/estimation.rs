//! State estimation from an IMU and delayed position fixes (issue 20): the paper scenario with
//! `[sensors] kind = "imu"` and the default sensors holds every row of SPEC 11, with the
//! estimate's RMS error over the run inside position 2 mm, velocity 1 cm/s, pitch 2 mrad.

mod common;

use dfmav_control::EstimateStatus;
use dfmav_scenario::{Override, Scenario};
use dfmav_sim::record::{Recorder, SimEvent, TickSample};
use dfmav_sim::sim::Simulation;

fn with(file: &str, settings: &[&str]) -> Scenario {
    let overrides: Vec<Override> = settings
        .iter()
        .map(|s| Override::parse(s).expect("override parses"))
        .collect();
    dfmav_scenario::load_with(&common::repo(&format!("scenarios/{file}")), &overrides)
        .expect("scenario loads")
}

/// Sums of squared estimation errors over the ticks with a valid estimate.
#[derive(Default)]
struct Errors {
    ticks: usize,
    waiting: usize,
    position: f64,
    velocity: f64,
    pitch: f64,
    worst_position: f64,
}

impl Recorder for Errors {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), dfmav_sim::SimError> {
        let Some(estimate) = sample.estimate else {
            return Ok(());
        };
        if estimate.status != EstimateStatus::Valid {
            self.waiting += 1;
            return Ok(());
        }
        let (e, t) = (&estimate.state, &sample.truth);
        if std::env::var("DBG").is_ok()
            && sample.time_nanos > 15_058_000_000
            && sample.time_nanos < 15_400_000_000
            && sample.time_nanos % 20_000_000 < 2_000_000
        {
            eprintln!(
                "{:.3} ex {:.4} tx {:.4} evx {:.4} tvx {:.4} ref {:.4} {:.4} acc {:.4} cmd {:.3} {:.3}",
                sample.time_nanos as f64 * 1e-9,
                e.x,
                t.x,
                e.xdot,
                t.xdot,
                sample.telemetry.reference.x,
                sample.telemetry.reference.xdot,
                sample.telemetry.law.accel,
                sample.telemetry.command.thrust,
                sample.telemetry.command.flap
            );
        }
        let position = (e.x - t.x).powi(2) + (e.z - t.z).powi(2);
        self.position += position;
        self.velocity += (e.xdot - t.xdot).powi(2) + (e.zdot - t.zdot).powi(2);
        self.pitch += (e.theta - t.theta).powi(2);
        self.worst_position = self.worst_position.max(position.sqrt());
        self.ticks += 1;
        Ok(())
    }

    fn event(&mut self, _: &SimEvent) -> Result<(), dfmav_sim::SimError> {
        Ok(())
    }
}

impl Errors {
    /// RMS of the 2D position and velocity errors and of the pitch error.
    fn rms(&self) -> (f64, f64, f64) {
        let n = self.ticks.max(1) as f64;
        (
            (self.position / n).sqrt(),
            (self.velocity / n).sqrt(),
            (self.pitch / n).sqrt(),
        )
    }
}

fn errors_of(scenario: &Scenario) -> Errors {
    let mut simulation = Simulation::new(scenario.config.clone()).expect("simulation");
    let mut errors = Errors::default();
    simulation.run(&mut errors).expect("run");
    errors
}

#[test]
fn the_paper_scenario_estimates_its_state_within_the_targets() {
    for precision in ["f64", "f32"] {
        let setting = format!("run.controller_precision=\"{precision}\"");
        let kind = if std::env::var("DBG_STATE").is_ok() {
            "sensors.kind=\"state\""
        } else {
            "sensors.kind=\"imu\""
        };
        let scenario = with("paper_dock_undock.toml", &[kind, &setting]);
        let errors = errors_of(&scenario);
        let (position, velocity, pitch) = errors.rms();
        eprintln!(
            "{precision}: RMS position {:.3} mm, velocity {:.2} mm/s, pitch {:.3} mrad, worst position {:.2} mm, {} ticks waiting",
            position * 1e3,
            velocity * 1e3,
            pitch * 1e3,
            errors.worst_position * 1e3,
            errors.waiting
        );
        assert!(position <= 2e-3, "{precision}: RMS position {position} m");
        assert!(velocity <= 1e-2, "{precision}: RMS velocity {velocity} m/s");
        assert!(pitch <= 2e-3, "{precision}: RMS pitch {pitch} rad");
        // The estimator waits for its first fix (10 ms late), then never stops.
        assert_eq!(errors.waiting, 10, "{precision}");
    }
}
