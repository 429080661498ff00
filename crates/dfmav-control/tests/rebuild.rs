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

#[test]
fn a_rebuilt_computer_is_the_one_new_builds_whatever_it_flew_before() {
    for (from, to) in [(paper(), robust_imu()), (robust_imu(), paper())] {
        let mut computer = FlightComputer::new(&from).unwrap();
        // Fly it a little first, so that every piece of state has moved.
        for k in 0..50 {
            computer.tick(&SensorFrame {
                time_nanos: k * from.period_nanos,
                state: State {
                    x: 0.1,
                    z: 2.8,
                    ..State::default()
                },
                ..SensorFrame::default()
            });
        }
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
    let before = state_of(&computer);
    let mut bad = robust_imu();
    bad.params.mass = f64::NAN;
    assert!(computer.rebuild(&bad).is_err());
    assert_eq!(state_of(&computer), before);
}
