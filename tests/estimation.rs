//! State estimation from an IMU and delayed position fixes (issue 20): the paper scenario with
//! `[sensors] kind = "imu"` and the default sensors holds every row of SPEC 11, with the
//! estimate's RMS error over the run inside position 2 mm, velocity 1 cm/s, pitch 2 mrad.

mod common;

use dfmav_control::EstimateStatus;
use dfmav_scenario::{Override, Scenario};
use dfmav_sim::record::{Recorder, SimEvent, TickSample};
use dfmav_sim::sim::Simulation;

fn with(file: &str, settings: &[&str]) -> Scenario {
    common::scenario_with(file, settings)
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
        let scenario = with(
            "paper_dock_undock.toml",
            &["sensors.kind=\"imu\"", &setting],
        );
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

#[test]
fn the_paper_scenario_with_an_imu_holds_every_row_of_spec_11() {
    let summary = common::run(&with("paper_dock_undock.toml", &["sensors.kind=\"imu\""])).summary;
    assert_eq!(summary.termination.name(), "mission_complete");
    assert!(summary.input_box_ok && summary.finite);
    let impacts = &summary.impacts;
    assert_eq!(impacts.len(), 2, "{impacts:?}");
    let (first, second) = (&impacts[0], &impacts[1]);
    assert!(
        (first.t - 14.9).abs() <= 0.3 && first.kind == "elastic",
        "{first:?}"
    );
    assert!((first.f_x - 1.0).abs() <= 0.3 && (first.contact_speed - 1.0).abs() <= 0.3);
    assert!(
        (second.t - 27.9).abs() <= 1.5 && second.kind == "inelastic",
        "{second:?}"
    );
    assert!(
        (second.contact_speed - 0.22).abs() <= 0.3 * 0.22,
        "{second:?}"
    );
    assert!((second.f_x - 0.57).abs() <= 0.3 * 0.57, "{second:?}");
    assert_eq!(summary.releases.len(), 1);
    let release = &summary.releases[0];
    // 2 s + 6 s after the docking, about 0.2 s into the rotation.
    assert!((release.t - (second.t + 8.2)).abs() <= 0.3, "{release:?}");
    assert!(
        (release.theta.to_degrees() + 8.8).abs() <= 4.0,
        "{release:?}"
    );
    // Free flight away from the wall after the release, no further contact.
    assert!(summary.impacts.iter().all(|i| i.t < release.t));
}

#[test]
fn every_built_in_scenario_reaches_its_goal_on_the_estimate() {
    for file in [
        "robust_dock.toml",
        "dock_slide_undock.toml",
        "gusty_dock.toml",
        "hover.toml",
    ] {
        for precision in ["f64", "f32"] {
            let setting = format!("run.controller_precision=\"{precision}\"");
            let summary = common::run(&with(file, &["sensors.kind=\"imu\"", &setting])).summary;
            assert_eq!(
                summary.termination.name(),
                "mission_complete",
                "{file} {precision}: {:?}",
                summary.faults
            );
            assert!(summary.faults.is_empty(), "{file} {precision}");
        }
    }
}

#[test]
fn a_worse_fix_needs_the_estimator_told_and_then_flies() {
    let worse = [
        "sensors.kind=\"imu\"",
        "sensors.fix.noise.x=0.005",
        "sensors.fix.noise.z=0.005",
        "sensors.fix.noise.theta=0.01",
    ];
    // Tuned for the default 0.5 mm fixes, the gate rejects the 5 mm ones and the filter
    // diverges: the run ends in the fault, not in a wrong docking.
    let untold = common::run(&with("robust_dock.toml", &worse)).summary;
    assert_eq!(untold.termination.name(), "estimator_diverged");
    assert!(
        untold.faults.iter().any(|f| f.kind == "estimator_diverged"),
        "{:?}",
        untold.faults
    );
    let mut told = worse.to_vec();
    told.extend([
        "controller.estimator.fix_position_noise=0.005",
        "controller.estimator.fix_pitch_noise=0.01",
    ]);
    let summary = common::run(&with("robust_dock.toml", &told)).summary;
    assert_eq!(
        summary.termination.name(),
        "mission_complete",
        "{:?}",
        summary.faults
    );
    // A value out of range is refused by name.
    let error = dfmav_scenario::load_with(
        &common::repo("scenarios/robust_dock.toml"),
        &[
            Override::parse("sensors.kind=\"imu\"").unwrap(),
            Override::parse("controller.estimator.gate=0.5").unwrap(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(error.contains("controller.estimator.gate"), "{error}");
}

/// The log carries the estimate (`/dfmav/estimate` beside every `/dfmav/state`), and `dfmav
/// info` computes from it the errors the run itself measured (to the log's single precision).
#[test]
fn the_logged_estimate_gives_info_the_runs_own_errors() {
    let scenario = with("paper_dock_undock.toml", &["sensors.kind=\"imu\""]);
    let errors = errors_of(&scenario);
    let (position, velocity, pitch) = errors.rms();
    let dir = tempfile::tempdir().unwrap();
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/paper_dock_undock.toml"
    );
    let dfmav = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_dfmav"))
            .args(args)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        out.stdout
    };
    dfmav(&[
        "run",
        file,
        "--set",
        "sensors.kind=\"imu\"",
        "-o",
        "imu.mcap",
        "-q",
    ]);
    let review: serde_json::Value =
        serde_json::from_slice(&dfmav(&["info", "imu.mcap", "--json"])).unwrap();
    let e = &review["estimation"];
    let close = |key: &str, want: f64| {
        let got = e[key].as_f64().unwrap();
        assert!((got - want).abs() <= 1e-3 * want, "{key}: {got} vs {want}");
    };
    close("rms_position", position);
    close("rms_velocity", velocity);
    close("rms_theta", pitch);
    close("max_position", errors.worst_position);
    assert_eq!(e["ticks_valid"].as_u64().unwrap(), errors.ticks as u64);
    assert_eq!(e["ticks_waiting"].as_u64().unwrap(), errors.waiting as u64);
    assert_eq!(e["divergences"].as_u64().unwrap(), 0);
    // A consistent filter: nearly every position error inside its 3 sigma.
    for share in e["within_3_sigma"].as_array().unwrap().iter().take(2) {
        assert!(share.as_f64().unwrap() > 0.98, "{e}");
    }
    // It found the wall where it is (5 m in the paper scenario) to a fraction of a mm.
    assert!(e["wall_error"].as_f64().unwrap().abs() < 1e-3, "{e}");
    let fixes = e["fixes"].as_array().unwrap();
    assert!(fixes[0].as_u64().unwrap() > 4_000, "{e}");
    let text = String::from_utf8(dfmav(&["info", "imu.mcap"])).unwrap();
    assert!(
        text.contains("estimation (/dfmav/estimate against the true state"),
        "{text}"
    );
    assert!(text.contains("RMS error      position"), "{text}");
    // A run without an estimator has no estimation section.
    dfmav(&["run", file, "-o", "state.mcap", "-q"]);
    let review: serde_json::Value =
        serde_json::from_slice(&dfmav(&["info", "state.mcap", "--json"])).unwrap();
    assert!(review["estimation"].is_null(), "{}", review["estimation"]);
}
