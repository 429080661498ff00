//! The paper's docking-rebound-recovery-docking-sliding-undocking plan (SPEC 10), as `const`
//! plans for `f32` and `f64`.

use crate::{FaultKind, Goal, Next, Phase, Plan, Primitive, Shape, Source, Trigger};

/// Capacity of [`PAPER_PLAN_F64`] / [`PAPER_PLAN_F32`].
pub const PAPER_PHASES: usize = 12;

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
}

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
                .on(Trigger::Docked, Next::Phase(SLIDE))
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
                .on(Trigger::AtTime(17 * SECOND), Next::Phase(APPROACH)),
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
                .on(Trigger::Docked, Next::Phase(SLIDE)),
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
            .with_special(HOVER, RECOVERY, RETREAT, EMERGENCY_UNDOCK)
            .with_docked(SLIDE)
            .with_goal(Goal::Phase {
                phase: DEPART,
                after_release: true,
            })
            .with_max_jerk(10.0)
    }};
}

/// The paper's plan (SPEC 10) in double precision, with the safe phases of SPEC 9. A docking
/// in a phase that does not expect one (an inelastic re-hit during `recovery`) slides.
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
}
