//! Closed-loop tests of the FF and VI controllers on the model crate's plant equations, and the
//! linearised FF closed loop (the damping findings of SPEC 8).

mod common;
#[path = "common/linearise.rs"]
mod linearise;

use linearise::hover_eigenvalues;

use common::{fly_contact, fly_free};
use dfmav_control::{
    Config, FlightComputer, FreeFlightGains, Phase, Plan, Primitive, Shape, Source,
};
use dfmav_model::{ContactState, Intervals, Params, Real, State, lateral_force};

/// A plan whose first phase is `first`, with the safe phases every plan needs.
fn plan_with<T: Real>(first: Phase<T>) -> Plan<T, 4> {
    let mut plan = Plan::new();
    plan.try_push(first).unwrap();
    let hover = Phase::new(
        "hover",
        Shape::Lateral {
            height: Source::Measured,
        },
        Source::Measured,
        Source::Given(T::ZERO),
        Primitive::Coast,
    );
    let recovery = plan.try_push(hover).unwrap();
    let on_wall = Phase::new(
        "wall",
        Shape::Slide {
            pitch: Source::Measured,
        },
        Source::Measured,
        Source::Given(T::ZERO),
        Primitive::Coast,
    );
    let contact = plan.try_push(on_wall).unwrap();
    plan.start = 0;
    plan.recovery = recovery;
    plan.safe_free_flight = recovery;
    plan.safe_contact = contact;
    plan.validate().unwrap();
    plan
}

fn hover_plan<T: Real>() -> Plan<T, 4> {
    plan_with(Phase::new(
        "hover",
        Shape::Lateral {
            height: Source::Given(T::lit(3.0)),
        },
        Source::Given(T::ZERO),
        Source::Given(T::ZERO),
        Primitive::Coast,
    ))
}

const PAPER_START: State<f64> = State {
    x: 0.1,
    xdot: 0.0,
    z: 2.8,
    zdot: 0.0,
    theta: 0.0,
    thetadot: 0.0,
};

fn hover_errors<T: Real>(gains: FreeFlightGains<T>, seconds: i64) -> (f64, f64, Vec<f64>) {
    let mut config = Config::standard(hover_plan::<T>(), 1_000_000);
    config.free_flight = gains;
    let mut computer = FlightComputer::new(&config).unwrap();
    let plant = Params::<f64>::paper();
    let (mut max_x, mut max_z) = (0.0_f64, 0.0_f64);
    let mut xs = Vec::new();
    fly_free(
        &mut computer,
        &plant,
        PAPER_START,
        seconds * 1000,
        |t, s, tel| {
            assert!(tel.command.is_inside_box(&Params::<T>::paper()));
            xs.push(s.x);
            if t >= 5.0 {
                max_x = max_x.max(s.x.abs());
                max_z = max_z.max((s.z - 3.0).abs());
            }
        },
    );
    (max_x, max_z, xs)
}

#[test]
fn hover_converges_from_the_paper_start() {
    let (max_x, max_z, _) = hover_errors(FreeFlightGains::<f64>::standard(), 10);
    assert!(max_x < 0.02, "|x~| up to {max_x} m over 5-10 s");
    assert!(max_z < 0.01, "|z~| up to {max_z} m over 5-10 s");
}

#[test]
fn single_and_double_precision_hover_agree() {
    let (_, _, xs64) = hover_errors(FreeFlightGains::<f64>::standard(), 10);
    let (max_x32, max_z32, xs32) = hover_errors(FreeFlightGains::<f32>::standard(), 10);
    assert!(max_x32 < 0.02 && max_z32 < 0.01);
    let worst = xs64
        .iter()
        .zip(&xs32)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // f32 carries ~7 digits; over 10 s of closed loop the trajectories stay within 0.1 mm.
    assert!(worst < 1e-4, "f32 and f64 hover differ by {worst} m");
}

#[test]
fn coasting_against_the_drag_mismatch_tracks_within_5_cm() {
    // Plant drag lambda_x = 1, controller's nominal 0.5 (the defaults).
    let plan = plan_with(Phase::new(
        "cruise",
        Shape::Lateral {
            height: Source::Given(3.0),
        },
        Source::Given(0.0),
        Source::Given(0.0),
        Primitive::Accelerate {
            accel: 2.0,
            until_rate: Some(1.0),
        },
    ));
    // Open air: no wall for 1 km, or the approach bound would end the cruise (SPEC 13).
    let mut config = Config::standard(plan, 1_000_000);
    config.params.wall_position = 1000.0;
    config.intervals = Intervals::around(&config.params);
    let mut computer = FlightComputer::new(&config).unwrap();
    let plant = Params::<f64>::paper();
    let start = State {
        x: 0.0,
        z: 3.0,
        ..State::default()
    };
    let mut worst = 0.0_f64;
    fly_free(&mut computer, &plant, start, 15_000, |t, _, tel| {
        if t >= 5.0 {
            assert!((tel.law.rate - 1.0).abs() < 1e-12);
            worst = worst.max(tel.error.x.abs());
        }
    });
    assert!(worst < 0.05, "|x~| up to {worst} m while coasting at 1 m/s");
}

#[test]
fn paper_gains_limit_cycle_in_hover() {
    let (max_x, _, xs) = hover_errors(FreeFlightGains::<f64>::paper(), 30);
    // The swing persists: over the last 10 s x still spans decimetres (SPEC 8: 0.27 m).
    let tail = &xs[20_000..];
    let span = tail.iter().cloned().fold(f64::MIN, f64::max)
        - tail.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 0.2, "x spans {span} m in the last 10 s");
    assert!(max_x > 0.1);
}

/// The smallest damping ratio `-re / |lambda|` among the oscillatory modes.
fn min_damping(eigenvalues: &[(f64, f64)]) -> f64 {
    eigenvalues
        .iter()
        .filter(|(_, im)| im.abs() > 1e-6)
        .map(|(re, im)| -re / re.hypot(*im))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn linearised_hover_is_well_damped_with_the_defaults() {
    let eigenvalues = hover_eigenvalues(&FreeFlightGains::standard());
    assert!(
        eigenvalues.iter().all(|(re, _)| *re < 0.0),
        "{eigenvalues:?}"
    );
    let zeta = min_damping(&eigenvalues);
    assert!(zeta >= 0.2, "damping ratio {zeta}: {eigenvalues:?}");
}

#[test]
fn linearised_hover_documents_the_gain_findings() {
    // The paper's eps = 0.5, K_P = 3.5: an unstable oscillatory lateral mode.
    let paper = hover_eigenvalues(&FreeFlightGains::paper());
    let worst = paper.iter().map(|(re, _)| *re).fold(f64::MIN, f64::max);
    assert!(worst > 0.0, "paper gains should be unstable: {paper:?}");
    // eps = 0.1, K_P = 10: stable but lightly damped (SPEC 8: 0.094).
    let light = dfmav_control::FreeFlightRecipe {
        eps: 0.1,
        ..dfmav_control::FreeFlightRecipe::standard()
    }
    .gains();
    let eigenvalues = hover_eigenvalues(&light);
    assert!(eigenvalues.iter().all(|(re, _)| *re < 0.0));
    let zeta = min_damping(&eigenvalues);
    assert!(zeta < 0.15, "damping ratio {zeta}");
}

#[test]
fn slide_at_half_a_metre_per_second_on_the_design_model() {
    // The slide the paper intended: 0.5 m/s, viscous friction only (what the VI law assumes).
    let plan = plan_with(Phase::new(
        "slide",
        Shape::Slide {
            pitch: Source::Measured,
        },
        Source::Measured,
        Source::Measured,
        Primitive::Trapezoid {
            peak_rate: 0.5,
            accel: 0.5,
            duration: 6.0,
        },
    ));
    let mut computer = FlightComputer::new(&Config::standard(plan, 1_000_000)).unwrap();
    let plant = Params::<f64>::paper();
    let start = ContactState {
        theta: 0.05,
        thetadot: 0.0,
        beta: 2.6,
        betadot: 0.0,
    };
    let (mut min_force, mut worst, mut peak) = (f64::INFINITY, 0.0_f64, 0.0_f64);
    let end = fly_contact(&mut computer, &plant, start, 6_000, |_, s, tel, command| {
        assert_eq!(tel.phase, 0, "no fault or phase change expected");
        min_force = min_force.min(lateral_force(&plant, s.theta, command));
        worst = worst.max(tel.contact_error.beta.abs());
        peak = peak.max(s.betadot);
    });
    assert!(min_force > 0.0, "F_X dropped to {min_force} N");
    assert!(worst < 0.01, "|beta~| up to {worst} m");
    assert!(peak > 0.45, "slide reached only {peak} m/s");
    // The trapezoid's area: 0.5 * (6 + 4) / 2 = 2.5 m.
    assert!((end.beta - 2.6 - 2.5).abs() < 0.01, "ended at {}", end.beta);
}
