//! A flight computer rebuilt in place (after a configuration upload) is the one `new` builds,
//! and gives its configuration back.

use dfmav_control::{
    ApproachSpec, Config, EstimatorConfig, FlightComputer, PAPER_PHASES, PAPER_PLAN_F64,
    SensorFrame, robust_plan,
};
use dfmav_model::State;

fn paper() -> Config<f64, PAPER_PHASES> {
    Config::standard(PAPER_PLAN_F64, 1_000_000)
}

fn robust_imu() -> Config<f64, PAPER_PHASES> {
    let base = paper();
    let (plan, _) = robust_plan(&base.params, &base.intervals, &ApproachSpec::standard()).unwrap();
    Config {
        plan: plan.resized(),
        estimator: Some(EstimatorConfig::standard(10, 10)),
        latency_ticks: 3,
        period_nanos: 2_000_000,
        ..base
    }
}

/// The computer's whole state, field by field (it has no `PartialEq`: its estimator's buffers
/// are compared by their debug form, NaN-free at rest).
fn state_of(computer: &FlightComputer<f64, PAPER_PHASES>) -> String {
    format!("{computer:?}")
}

/// Another estimator's settings: a rebuild between two computers with estimators resets the
/// filter in place.
fn robust_imu_slower_fixes() -> Config<f64, PAPER_PHASES> {
    Config {
        estimator: Some(EstimatorConfig::standard(5, 5)),
        ..robust_imu()
    }
}

/// Every pair of configurations a rebuild goes between: without and with an estimator, both
/// ways, and between two estimators.
fn transitions() -> [(Config<f64, PAPER_PHASES>, Config<f64, PAPER_PHASES>); 3] {
    [
        (paper(), robust_imu()),
        (robust_imu(), paper()),
        (robust_imu(), robust_imu_slower_fixes()),
    ]
}

/// Flies `computer` a little, so that every piece of its state has moved.
fn fly(computer: &mut FlightComputer<f64, PAPER_PHASES>, period_nanos: i64) {
    for k in 0..50 {
        computer.tick(&SensorFrame {
            time_nanos: k * period_nanos,
            state: State {
                x: 0.1,
                z: 2.8,
                ..State::default()
            },
            ..SensorFrame::default()
        });
    }
}

#[test]
fn a_rebuilt_computer_is_the_one_new_builds_whatever_it_flew_before() {
    for (from, to) in transitions() {
        let mut computer = FlightComputer::new(&from).unwrap();
        fly(&mut computer, from.period_nanos);
        computer.rebuild(&to).unwrap();
        assert_eq!(
            state_of(&computer),
            state_of(&FlightComputer::new(&to).unwrap())
        );
        let mut back = paper();
        computer.write_config(&mut back);
        assert_eq!(format!("{back:?}"), format!("{to:?}"));
    }
}

#[test]
fn a_refused_rebuild_leaves_the_computer_as_it_was() {
    let mut computer = FlightComputer::new(&paper()).unwrap();
    fly(&mut computer, paper().period_nanos);
    let before = state_of(&computer);
    let mut bad = robust_imu();
    bad.params.mass = f64::NAN;
    assert!(computer.rebuild(&bad).is_err());
    assert_eq!(state_of(&computer), before);
}

#[test]
fn a_configuration_changed_in_place_is_flown_once_it_validates() {
    for (from, to) in transitions() {
        let mut computer = FlightComputer::new(&from).unwrap();
        fly(&mut computer, from.period_nanos);
        *computer.config_mut() = to;
        computer.reconfigure().unwrap();
        assert_eq!(
            state_of(&computer),
            state_of(&FlightComputer::new(&to).unwrap())
        );
        assert_eq!(format!("{:?}", computer.config()), format!("{to:?}"));
    }
    // Refused: the computer stays the one it was, flown state and all, and takes its
    // configuration back when the value is restored; reconfigured then, it starts afresh.
    let mut computer = FlightComputer::new(&paper()).unwrap();
    fly(&mut computer, paper().period_nanos);
    let before = state_of(&computer);
    computer.config_mut().params.mass = f64::NAN;
    assert!(computer.reconfigure().is_err());
    computer.config_mut().params.mass = paper().params.mass;
    assert_eq!(state_of(&computer), before);
    computer.reconfigure().unwrap();
    assert_eq!(
        state_of(&computer),
        state_of(&FlightComputer::new(&paper()).unwrap())
    );
}
