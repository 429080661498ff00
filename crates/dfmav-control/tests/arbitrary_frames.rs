//! For arbitrary sensor frames (finite, huge, NaN, infinite), the command is finite and inside
//! the input box, and the tick never panics.

use dfmav_control::{
    Config, EstimatorConfig, FlightComputer, ImuSample, PAPER_PHASES, PAPER_PLAN_F32,
    PAPER_PLAN_F64, PositionFix, SensorFrame,
};
use dfmav_model::{Params, Real, State};
use proptest::prelude::*;

/// Any f64: ordinary values, huge ones, zero, NaN and both infinities.
fn any_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0..10.0f64,
        1 => prop::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(0.0),
    ]
}

fn any_frame() -> impl Strategy<Value = (State<f64>, bool, u32, i64, bool)> {
    (
        (
            any_value(),
            any_value(),
            any_value(),
            any_value(),
            any_value(),
            any_value(),
        ),
        any::<bool>(),
        0u32..4,
        -2i64..3,
        any::<bool>(),
    )
        .prop_map(
            |((x, xdot, z, zdot, theta, thetadot), contact, impacts, jitter, interrupt)| {
                (
                    State {
                        x,
                        xdot,
                        z,
                        zdot,
                        theta,
                        thetadot,
                    },
                    contact,
                    impacts,
                    jitter,
                    interrupt,
                )
            },
        )
}

fn run<T: Real>(
    computer: &mut FlightComputer<T, PAPER_PHASES>,
    frames: &[(State<f64>, bool, u32, i64, bool)],
) -> Result<(), TestCaseError> {
    run_with(computer, frames, false)
}

/// As [`run`]; with `inertial`, every frame also carries an IMU sample and a fix made of the
/// same arbitrary values (the fix taken 10 ms before, give or take the jitter).
fn run_with<T: Real>(
    computer: &mut FlightComputer<T, PAPER_PHASES>,
    frames: &[(State<f64>, bool, u32, i64, bool)],
    inertial: bool,
) -> Result<(), TestCaseError> {
    let params = Params::<T>::paper();
    let mut count = 0u32;
    let mut now = 0i64;
    for (state, contact, impacts, jitter, interrupt) in frames {
        count = count.wrapping_add(*impacts);
        now += 1_000_000;
        let frame = SensorFrame {
            time_nanos: now + jitter * 100_000,
            state: State {
                x: T::lit(state.x),
                xdot: T::lit(state.xdot),
                z: T::lit(state.z),
                zdot: T::lit(state.zdot),
                theta: T::lit(state.theta),
                thetadot: T::lit(state.thetadot),
            },
            contact: *contact,
            impact_count: count,
            imu: inertial.then(|| ImuSample {
                gyro: T::lit(state.thetadot),
                accel_x: T::lit(state.xdot),
                accel_z: T::lit(state.zdot),
            }),
            fix: inertial.then(|| PositionFix {
                taken_nanos: now - 10_000_000 + jitter * 500_000,
                x: T::lit(state.x),
                z: T::lit(state.z),
                theta: T::lit(state.theta),
            }),
        };
        let command = if *interrupt {
            computer.interrupt(&frame)
        } else {
            computer.tick(&frame)
        };
        prop_assert!(
            command.thrust.is_finite() && command.flap.is_finite(),
            "{command:?}"
        );
        prop_assert!(command.is_inside_box(&params), "{command:?}");
        let telemetry = computer.telemetry();
        prop_assert!(telemetry.lateral_force.is_finite());
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn every_frame_gives_a_bounded_command(frames in prop::collection::vec(any_frame(), 1..200)) {
        let mut computer = FlightComputer::new(&Config::standard(PAPER_PLAN_F64, 1_000_000)).unwrap();
        run(&mut computer, &frames)?;
        let mut computer = FlightComputer::new(&Config::standard(PAPER_PLAN_F32, 1_000_000)).unwrap();
        run(&mut computer, &frames)?;
    }

    /// The same for a computer that predicts across a latency and one that estimates from an
    /// IMU and fixes (any values in both, the fixes early, late or on time).
    #[test]
    fn every_frame_gives_a_bounded_command_when_predicted_or_estimated(
        frames in prop::collection::vec(any_frame(), 1..200),
    ) {
        let predicting = Config {
            latency_ticks: 3,
            ..Config::standard(PAPER_PLAN_F64, 1_000_000)
        };
        let mut computer = FlightComputer::new(&predicting).unwrap();
        run(&mut computer, &frames)?;
        let estimating = Config {
            estimator: Some(EstimatorConfig::standard(10, 10)),
            ..Config::standard(PAPER_PLAN_F64, 1_000_000)
        };
        let mut computer = FlightComputer::new(&estimating).unwrap();
        run_with(&mut computer, &frames, true)?;
        let estimating = Config {
            estimator: Some(EstimatorConfig::standard(10, 10)),
            ..Config::standard(PAPER_PLAN_F32, 1_000_000)
        };
        let mut computer = FlightComputer::new(&estimating).unwrap();
        run_with(&mut computer, &frames, true)?;
    }

    /// Plausible frames after a garbage prefix: the computer recovers to normal commands.
    #[test]
    fn valid_frames_after_garbage_are_handled(frames in prop::collection::vec(any_frame(), 1..50)) {
        let mut computer = FlightComputer::new(&Config::standard(PAPER_PLAN_F64, 1_000_000)).unwrap();
        run(&mut computer, &frames)?;
        let calm = (State { x: 1.0, z: 3.0, ..State::default() }, false, 0, 0, false);
        run(&mut computer, &[calm; 20])?;
        prop_assert!(!computer.telemetry().safe_command);
    }
}
