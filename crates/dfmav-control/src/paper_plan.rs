//! The paper's docking-rebound-recovery-docking-sliding-undocking plan (SPEC 10), as `const`
//! plans for `f32` and `f64`.

use crate::{FaultKind, Goal, Next, Phase, Plan, Primitive, Shape, Source, Trigger};

/// Capacity of [`PAPER_PLAN_F64`] / [`PAPER_PLAN_F32`].
pub const PAPER_PHASES: usize = 18;

/// Phase ids of the paper plan, for tests and logs.
pub mod phase {
    use crate::PhaseId;
    /// Hover at `(0, 3)` for 10 s.
    pub const HOVER: PhaseId = 0;
    /// Dock attempt 1: `rho'' = 2` until `rho' = 1`.
    pub const DOCK: PhaseId = 1;
    /// Recovery after a rebound: `rho'' = -5` until `rho' = -0.5`.
    pub const RECOVERY: PhaseId = 2;
    /// Dock attempt 2, approach at 0.1 m/s.
    pub const APPROACH: PhaseId = 3;
    /// Dock attempt 2, final push at 0.2 m/s^2.
    pub const PUSH: PhaseId = 4;
    /// Slide along the wall (trapezoid, 6 s).
    pub const SLIDE: PhaseId = 5;
    /// Hold on the wall for 2 s.
    pub const HOLD: PhaseId = 6;
    /// Undock: rotate at -10 rad/s^2 until the contact is lost.
    pub const ROTATE: PhaseId = 7;
    /// Depart: `rho'' = -2` until `rho' = -0.5`.
    pub const DEPART: PhaseId = 8;
    /// Safe phase in free flight: retreat 1.4 m and hover.
    pub const RETREAT: PhaseId = 9;
    /// Safe phase in contact: rotate away from the wall.
    pub const EMERGENCY_UNDOCK: PhaseId = 10;
    /// Last resort in contact: hold on the wall.
    pub const WALL_HOLD: PhaseId = 11;
    /// After a docking the paper does not plan (at the first attempt's 1 m/s, on a wall whose
    /// law docks it): rotate away from the wall, slowly, down to the slide pitch (at once if the
    /// pitch is already at or below it), as the `robust` plan's `level`.
    pub const LEVEL: PhaseId = 12;
    /// After a rebound of the second attempt: back off about 0.12 m and stop.
    pub const BACK_OFF: PhaseId = 13;
    /// At rest before the redock.
    pub const SETTLE: PhaseId = 14;
    /// The redock: creep towards the wall at a slow rate ([`crate::design_redock`] with the
    /// standard spec).
    pub const CREEP: PhaseId = 15;
    /// The redock after the creep's contact: press towards the wall, again after every
    /// rebound, until a contact docks.
    pub const PRESS: PhaseId = 16;
    /// On the wall after a docking below the slide pitch: rotate towards the wall, slowly, up
    /// to it.
    pub const TILT: PhaseId = 17;
}

/// The paper plan's redock press, m/s^2 and m/s (`ApproachSpec::standard`'s `redock_accel`
/// and `redock_rate`): on the default intervals around the paper's law it docks at the third
/// contact on the worst law (a test holds the two equal).
pub(crate) const PAPER_PRESS: (f64, f64) = (0.5, 0.05);

/// The largest pitch the paper plan slides at after a docking it did not plan, rad (the
/// `robust` plan's `slide_pitch`).
pub(crate) const PAPER_LEVEL_PITCH: f64 = 0.05;

const SECOND: i64 = 1_000_000_000;

macro_rules! paper_plan {
    ($t:ty) => {{
        use phase::*;
        let lateral_keep: Shape<$t> = Shape::Lateral {
            height: Source::Keep,
        };
        Plan::<$t, PAPER_PHASES>::new()
            .with(
                Phase::new(
                    "hover",
                    Shape::Lateral {
                        height: Source::Given(3.0),
                    },
                    Source::Given(0.0),
                    Source::Given(0.0),
                    Primitive::Coast,
                )
                .on(Trigger::Elapsed(10 * SECOND), Next::Phase(DOCK)),
            )
            .with(
                Phase::new(
                    "dock",
                    lateral_keep,
                    Source::Keep,
                    Source::Keep,
                    Primitive::Accelerate {
                        accel: 2.0,
                        until_rate: Some(1.0),
                    },
                )
                .on(Trigger::Docked, Next::Phase(LEVEL))
                .on(Trigger::Rebound, Next::Phase(RECOVERY)),
            )
            .with(
                Phase::new(
                    "recovery",
                    lateral_keep,
                    Source::Measured,
                    Source::Measured,
                    Primitive::Accelerate {
                        accel: -5.0,
                        until_rate: Some(-0.5),
                    },
                )
                .on(Trigger::AtTime(17 * SECOND), Next::Phase(APPROACH))
                .on(Trigger::Rebound, Next::Phase(PRESS)),
            )
            .with(
                Phase::new(
                    "approach",
                    lateral_keep,
                    Source::Keep,
                    Source::Given(0.1),
                    Primitive::Coast,
                )
                .on(Trigger::Docked, Next::Phase(SLIDE))
                .on(Trigger::Rebound, Next::Phase(BACK_OFF))
                .on(Trigger::WallDistanceBelow(0.45), Next::Phase(PUSH)),
            )
            .with(
                Phase::new(
                    "push",
                    lateral_keep,
                    Source::Keep,
                    Source::Keep,
                    Primitive::Accelerate {
                        accel: 0.2,
                        until_rate: None,
                    },
                )
                .on(Trigger::Docked, Next::Phase(SLIDE))
                .on(Trigger::Rebound, Next::Phase(BACK_OFF)),
            )
            .with(
                Phase::new(
                    "slide",
                    Shape::Slide {
                        pitch: Source::Measured,
                    },
                    Source::Measured,
                    Source::Measured,
                    Primitive::Trapezoid {
                        peak_rate: 0.1,
                        accel: 0.1,
                        duration: 6.0,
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
                    Source::Given(0.0),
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
                    Source::Given(0.0),
                    Primitive::Accelerate {
                        accel: -10.0,
                        until_rate: None,
                    },
                )
                .on(Trigger::ContactLost, Next::Phase(DEPART))
                .on(
                    Trigger::ValueBelow(-0.3),
                    Next::Fault(FaultKind::UndockFailed),
                ),
            )
            .with(
                Phase::new(
                    "depart",
                    Shape::Lateral {
                        height: Source::Measured,
                    },
                    Source::Measured,
                    Source::Measured,
                    Primitive::Accelerate {
                        accel: -2.0,
                        until_rate: Some(-0.5),
                    },
                )
                .on(Trigger::Docked, Next::Phase(ROTATE))
                .on(Trigger::Rebound, Next::Phase(DEPART)),
            )
            .with(
                Phase::new(
                    "retreat",
                    Shape::Lateral {
                        height: Source::Measured,
                    },
                    Source::Measured,
                    Source::Measured,
                    Primitive::Trapezoid {
                        peak_rate: -0.5,
                        accel: 2.0,
                        duration: 3.0,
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
                    Source::Given(0.0),
                    Primitive::Accelerate {
                        accel: -10.0,
                        until_rate: None,
                    },
                )
                .on(Trigger::ContactLost, Next::Phase(RETREAT))
                .on(Trigger::ValueBelow(-0.3), Next::Phase(WALL_HOLD)),
            )
            .with(
                Phase::new(
                    "wall_hold",
                    Shape::Slide {
                        pitch: Source::Measured,
                    },
                    Source::Measured,
                    Source::Given(0.0),
                    Primitive::Coast,
                )
                .on(Trigger::ContactLost, Next::Phase(RETREAT)),
            )
            .with(crate::level(
                PAPER_LEVEL_PITCH as $t,
                (PAPER_LEVEL_PITCH - crate::TILT_BAND) as $t,
                (-crate::SLOW_ROTATION.0 as $t, -crate::SLOW_ROTATION.1 as $t),
                (TILT, SLIDE, PRESS),
            ))
            .with(
                Phase::new(
                    "back_off",
                    lateral_keep,
                    Source::Measured,
                    Source::Measured,
                    Primitive::Trapezoid {
                        peak_rate: -0.1,
                        accel: 1.0,
                        duration: 1.2,
                    },
                )
                .on(Trigger::Elapsed(1_200_000_000), Next::Phase(SETTLE))
                .on(Trigger::Rebound, Next::Phase(PRESS)),
            )
            .with(
                Phase::new(
                    "settle",
                    lateral_keep,
                    Source::Keep,
                    Source::Given(0.0),
                    Primitive::Coast,
                )
                .on(Trigger::Elapsed(1_500_000_000), Next::Phase(CREEP)),
            )
            .with(
                crate::creep(PAPER_PRESS.0 as $t, PAPER_PRESS.1 as $t, PRESS)
                    .on(Trigger::Docked, Next::Phase(LEVEL)),
            )
            .with(crate::press(PAPER_PRESS.0 as $t, PRESS).on(Trigger::Docked, Next::Phase(LEVEL)))
            .with(crate::tilt(
                PAPER_LEVEL_PITCH as $t,
                (crate::SLOW_ROTATION.0 as $t, crate::SLOW_ROTATION.1 as $t),
                (SLIDE, PRESS),
            ))
            .with_special(HOVER, RECOVERY, RETREAT, EMERGENCY_UNDOCK)
            .with_docked(LEVEL)
            .with_max_rebounds(crate::REDOCK_MAX_REBOUNDS)
            .with_goal(Goal::Phase {
                phase: DEPART,
                after_release: true,
            })
            .with_max_jerk(10.0)
    }};
}

/// The paper's plan (SPEC 10) in double precision, with the safe phases of SPEC 9 and what
/// SPEC 13's realistic world needs beyond the paper (the paper's run never enters them): a
/// docking the paper does not plan (its first attempt on a wall whose law docks it, a re-hit
/// during `recovery`) levels and slides; a rebound of the second attempt backs off and presses
/// until a contact docks.
pub const PAPER_PLAN_F64: Plan<f64, PAPER_PHASES> = paper_plan!(f64);
/// The paper's plan (SPEC 10) in single precision, for firmware.
pub const PAPER_PLAN_F32: Plan<f32, PAPER_PHASES> = paper_plan!(f32);

/// Float types with a ready-made paper plan, so generic code can name it as `T::PAPER_PLAN`.
pub trait PaperPlan: dfmav_model::Real {
    /// The paper's plan in this precision.
    const PAPER_PLAN: Plan<Self, PAPER_PHASES>;
}

impl PaperPlan for f64 {
    const PAPER_PLAN: Plan<f64, PAPER_PHASES> = PAPER_PLAN_F64;
}

impl PaperPlan for f32 {
    const PAPER_PLAN: Plan<f32, PAPER_PHASES> = PAPER_PLAN_F32;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_plans_validate() {
        assert_eq!(PAPER_PLAN_F64.validate(), Ok(()));
        assert_eq!(PAPER_PLAN_F32.validate(), Ok(()));
        assert_eq!(PAPER_PLAN_F64.len(), PAPER_PHASES);
    }

    #[test]
    fn the_paper_press_is_the_standard_redock() {
        let spec = crate::ApproachSpec::<f64>::standard();
        assert_eq!(PAPER_PRESS, (spec.redock_accel, spec.redock_rate));
        let params = dfmav_model::Params::<f64>::paper_nominal();
        let intervals = dfmav_model::Intervals::around(&params);
        let design = crate::design_redock(&params, &intervals, &spec).unwrap();
        assert!(design.contacts + 2 <= crate::REDOCK_MAX_REBOUNDS);
    }
}
