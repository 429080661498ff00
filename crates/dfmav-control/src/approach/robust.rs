//! The `robust` plan: the designed approach of [`super`] inside a whole mission, with a
//! recovery after a rebound and safe phases in both modes.

use dfmav_model::{Intervals, Params, Real};

use super::{
    ApproachDesign, ApproachSpec, DesignError, creep, design_approach, level, press, tilt,
};
use crate::{FaultKind, Goal, Next, Phase, Plan, Primitive, Shape, Source, Trigger};

/// Capacity of [`robust_plan`].
pub const ROBUST_PHASES: usize = 17;

/// Phase ids of the `robust` plan.
pub mod robust_phase {
    use crate::PhaseId;
    /// Hover at `(0, 3)` for 10 s.
    pub const HOVER: PhaseId = 0;
    /// Accelerate towards the wall to the cruise speed.
    pub const TRANSIT: PhaseId = 1;
    /// Brake to the approach's start rate, then coast (settling).
    pub const BRAKE: PhaseId = 2;
    /// The designed exponential approach.
    pub const APPROACH: PhaseId = 3;
    /// On the wall after docking: rotate away from it, slowly, down to the slide pitch (at once
    /// if the pitch is already at or below it).
    pub const LEVEL: PhaseId = 4;
    /// Slide along the wall (trapezoid, 6 s).
    pub const SLIDE: PhaseId = 5;
    /// Hold on the wall for 2 s.
    pub const HOLD: PhaseId = 6;
    /// Undock: rotate at -10 rad/s^2 until the contact is lost.
    pub const ROTATE: PhaseId = 7;
    /// Depart: `rho'' = -2` until `rho' = -0.5`.
    pub const DEPART: PhaseId = 8;
    /// After a rebound: back off about 0.12 m and stop.
    pub const RECOVERY: PhaseId = 9;
    /// At rest before the redock.
    pub const SETTLE: PhaseId = 10;
    /// Safe phase in free flight: retreat and hover.
    pub const RETREAT: PhaseId = 11;
    /// Safe phase in contact: rotate away from the wall.
    pub const EMERGENCY_UNDOCK: PhaseId = 12;
    /// Last resort in contact: hold on the wall.
    pub const WALL_HOLD: PhaseId = 13;
    /// The redock after a rebound: creep towards the wall at a slow rate
    /// ([`crate::design_redock`]).
    pub const CREEP: PhaseId = 14;
    /// The redock after the creep's contact: press towards the wall, again after every
    /// rebound, until a contact docks.
    pub const PRESS: PhaseId = 15;
    /// On the wall after a docking below the slide pitch: rotate towards the wall, slowly, up
    /// to it.
    pub const TILT: PhaseId = 16;
}

const SECOND: i64 = 1_000_000_000;

/// The `robust` plan: hover, transit, designed approach, docking at the first contact, slide,
/// hold, rotate-undock, depart; after a rebound (a law of the compliance intervals the first
/// approach cannot dock on, or a wall outside the interval) it backs off, settles and presses
/// towards the wall until a contact docks ([`crate::design_redock`]; the plan allows
/// [`crate::REDOCK_MAX_REBOUNDS`] rebounds in a row). An inelastic docking in any free-flight phase
/// levels and slides ([`Plan::docked`]).
///
/// # Errors
/// As [`design_approach`].
pub fn robust_plan<T: Real>(
    params: &Params<T>,
    intervals: &Intervals<T>,
    spec: &ApproachSpec<T>,
) -> Result<(Plan<T, ROBUST_PHASES>, ApproachDesign<T>), DesignError<T>> {
    use robust_phase::{DEPART, EMERGENCY_UNDOCK, HOVER, LEVEL, RECOVERY, RETREAT};
    let design = design_approach(params, intervals, spec)?;
    let plan = docking_phases(Plan::new(), spec, &design);
    let plan = recovery_phases(wall_phases(plan, spec), spec, &design)
        .with_special(HOVER, RECOVERY, RETREAT, EMERGENCY_UNDOCK)
        .with_max_rebounds(super::REDOCK_MAX_REBOUNDS)
        .with_docked(LEVEL)
        .with_goal(Goal::Phase {
            phase: DEPART,
            after_release: true,
        })
        .with_max_jerk(T::lit(crate::DEFAULT_MAX_JERK));
    Ok((plan, design))
}

/// Holds the height it has (the free-flight phases that move along `x`).
fn keep<T: Real>() -> Shape<T> {
    Shape::Lateral {
        height: Source::Keep,
    }
}

/// Starts from the measured height.
fn measured<T: Real>() -> Shape<T> {
    Shape::Lateral {
        height: Source::Measured,
    }
}

/// Phases 0-3, free flight up to the first contact: hover, transit, brake and the designed
/// approach.
fn docking_phases<T: Real>(
    plan: Plan<T, ROBUST_PHASES>,
    spec: &ApproachSpec<T>,
    design: &ApproachDesign<T>,
) -> Plan<T, ROBUST_PHASES> {
    use robust_phase::{APPROACH, BRAKE, LEVEL, TRANSIT};
    let lit = T::lit;
    plan.with(
        Phase::new(
            "hover",
            Shape::Lateral {
                height: Source::Given(lit(3.0)),
            },
            Source::Given(T::ZERO),
            Source::Given(T::ZERO),
            Primitive::Coast,
        )
        .on(Trigger::Elapsed(10 * SECOND), Next::Phase(TRANSIT)),
    )
    .with(
        Phase::new(
            "transit",
            keep(),
            Source::Keep,
            Source::Keep,
            Primitive::Accelerate {
                accel: spec.cruise_accel,
                until_rate: Some(spec.cruise_rate),
            },
        )
        .on(
            Trigger::WallDistanceBelow(design.brake_distance),
            Next::Phase(BRAKE),
        ),
    )
    .with(
        Phase::new(
            "brake",
            keep(),
            Source::Keep,
            Source::Keep,
            Primitive::Accelerate {
                accel: -spec.cruise_accel,
                until_rate: Some(spec.start_rate),
            },
        )
        .on(
            Trigger::WallDistanceBelow(design.start_distance),
            Next::Phase(APPROACH),
        ),
    )
    .with(
        Phase::new(
            "approach",
            keep(),
            Source::Keep,
            Source::Given(design.start_rate),
            Primitive::Exponential {
                gain: design.gain,
                until_rate: design.until_rate,
            },
        )
        .on(Trigger::Docked, Next::Phase(LEVEL))
        .on(
            Trigger::WallDistanceBelow(design.give_up_distance),
            Next::Fault(FaultKind::WallNotFound),
        ),
    )
}

/// Phases 4-8, on the wall and away from it: level, slide, hold, rotate-undock and depart.
fn wall_phases<T: Real>(
    plan: Plan<T, ROBUST_PHASES>,
    spec: &ApproachSpec<T>,
) -> Plan<T, ROBUST_PHASES> {
    use robust_phase::{DEPART, HOLD, PRESS, ROTATE, SLIDE, TILT};
    let lit = T::lit;
    plan.with(level(
        spec.slide_pitch,
        spec.slide_pitch - lit(super::TILT_BAND),
        (-lit(super::SLOW_ROTATION.0), -lit(super::SLOW_ROTATION.1)),
        (TILT, SLIDE, PRESS),
    ))
    .with(
        Phase::new(
            "slide",
            Shape::Slide {
                pitch: Source::Measured,
            },
            Source::Measured,
            Source::Measured,
            Primitive::Trapezoid {
                peak_rate: lit(0.08),
                accel: lit(0.1),
                duration: lit(6.0),
            },
        )
        .on(Trigger::Elapsed(6 * SECOND), Next::Phase(HOLD))
        .on(Trigger::ContactLost, Next::Fault(FaultKind::ContactLost)),
    )
    .with(
        Phase::new(
            "hold",
            Shape::Slide {
                pitch: Source::Keep,
            },
            Source::Keep,
            Source::Given(T::ZERO),
            Primitive::Coast,
        )
        .on(Trigger::Elapsed(2 * SECOND), Next::Phase(ROTATE))
        .on(Trigger::ContactLost, Next::Fault(FaultKind::ContactLost)),
    )
    .with(
        Phase::new(
            "rotate",
            Shape::Rotate {
                height: Source::Measured,
            },
            Source::Measured,
            Source::Given(T::ZERO),
            Primitive::Accelerate {
                accel: lit(-10.0),
                until_rate: None,
            },
        )
        .on(Trigger::ContactLost, Next::Phase(DEPART))
        .on(
            Trigger::ValueBelow(lit(-0.3)),
            Next::Fault(FaultKind::UndockFailed),
        ),
    )
    .with(
        Phase::new(
            "depart",
            measured(),
            Source::Measured,
            Source::Measured,
            Primitive::Accelerate {
                accel: lit(-2.0),
                until_rate: Some(lit(-0.5)),
            },
        )
        .on(Trigger::Docked, Next::Phase(ROTATE))
        .on(Trigger::Rebound, Next::Phase(DEPART)),
    )
}

/// Phases 9-16: the recovery and settling after a rebound, the safe phases of both modes, and
/// the redock.
fn recovery_phases<T: Real>(
    plan: Plan<T, ROBUST_PHASES>,
    spec: &ApproachSpec<T>,
    design: &ApproachDesign<T>,
) -> Plan<T, ROBUST_PHASES> {
    use robust_phase::{CREEP, EMERGENCY_UNDOCK, LEVEL, PRESS, RETREAT, SETTLE, WALL_HOLD};
    let lit = T::lit;
    plan.with(
        Phase::new(
            "recovery",
            keep(),
            Source::Measured,
            Source::Measured,
            Primitive::Trapezoid {
                peak_rate: lit(-0.1),
                accel: T::ONE,
                duration: lit(1.2),
            },
        )
        .on(Trigger::Elapsed(1_200_000_000), Next::Phase(SETTLE))
        // Back on the wall before it is clear (the pitch that pushed towards it turns away no
        // faster than the contact point clears): the redock's press starts there.
        .on(Trigger::Rebound, Next::Phase(PRESS)),
    )
    .with(
        Phase::new(
            "settle",
            keep(),
            Source::Keep,
            Source::Given(T::ZERO),
            Primitive::Coast,
        )
        .on(Trigger::Elapsed(1_500_000_000), Next::Phase(CREEP)),
    )
    .with(
        Phase::new(
            "retreat",
            measured(),
            Source::Measured,
            Source::Measured,
            Primitive::Trapezoid {
                peak_rate: lit(-0.5),
                accel: lit(2.0),
                duration: lit(3.0),
            },
        )
        .on(Trigger::Docked, Next::Phase(EMERGENCY_UNDOCK))
        .on(Trigger::Rebound, Next::Phase(RETREAT)),
    )
    .with(
        Phase::new(
            "emergency_undock",
            Shape::Rotate {
                height: Source::Measured,
            },
            Source::Measured,
            Source::Given(T::ZERO),
            Primitive::Accelerate {
                accel: lit(-10.0),
                until_rate: None,
            },
        )
        .on(Trigger::ContactLost, Next::Phase(RETREAT))
        .on(Trigger::ValueBelow(lit(-0.3)), Next::Phase(WALL_HOLD)),
    )
    .with(
        Phase::new(
            "wall_hold",
            Shape::Slide {
                pitch: Source::Measured,
            },
            Source::Measured,
            Source::Given(T::ZERO),
            Primitive::Coast,
        )
        .on(Trigger::ContactLost, Next::Phase(RETREAT)),
    )
    .with(
        creep(design.redock.accel, design.redock.rate, PRESS)
            .on(Trigger::Docked, Next::Phase(LEVEL)),
    )
    .with(press(design.redock.accel, PRESS).on(Trigger::Docked, Next::Phase(LEVEL)))
    .with(tilt(
        spec.slide_pitch,
        (
            T::lit(super::SLOW_ROTATION.0),
            T::lit(super::SLOW_ROTATION.1),
        ),
        (robust_phase::SLIDE, PRESS),
    ))
}
