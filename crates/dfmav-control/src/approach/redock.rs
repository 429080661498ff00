//! The redock after a rebound (SPEC 13): slow and firm enough to dock on the worst impact law
//! of the controller's intervals.
//!
//! # Why a press, not a faster or a slower approach
//! An impact docks when `F_X / (M alpha_V_dot)` is above the law's threshold `T` (1/s; 13.6 for
//! the stiffest, least damped law of the default +-50 % box, against 1.5 for the nominal law).
//! In free flight the lateral force follows the reference, `F_X ~ M a + lambda v`, so a first
//! contact docks on that law only with `a >= 13 v`: a vehicle that started from rest less than
//! about 0.15 s before it touched, a few millimetres from the wall. The wall is not known that
//! well (the sensors' 2 mm noise alone). What is certain is the law's other side: after an
//! elastic contact the vehicle leaves the wall at `c_R` times its arrival speed, and a constant
//! push `a` brings it back at that speed. Each contact of a press is slower by `c_R` under the
//! same push, its ratio `a / v` larger by `1 / c_R`, and it docks at the first contact whose
//! ratio is above the threshold.
//!
//! # The design
//! The redock creeps towards the wall at `redock_rate` (its first contact, at that rate with no
//! push, is counted as elastic whatever the law); after that contact's rebound it presses: the
//! same acceleration `redock_accel` with no rate limit, from the measured state, again after
//! every rebound. With the largest
//! restitution `redock_restitution`, contact `n >= 2` arrives at `rate c^(n-1)` with the ratio
//! `accel / (rate c^(n-1)) + lambda_x0 / M_U` (the nominal drag, whose plant value only
//! raises it; the heaviest mass of the interval). [`design_redock`] finds the worst threshold on a
//! grid of the compliance box (the threshold is discontinuous in it, so corners alone do not do)
//! and the first contact whose ratio is `margin` times above it.

use dfmav_model::{Intervals, Params, Real, inelastic_threshold};

use super::{ApproachSpec, DesignError};
use crate::{Next, Phase, PhaseId, Primitive, Shape, Source, Trigger};

/// Grid points per axis of the compliance box that [`design_redock`] searches (corners
/// included).
pub const REDOCK_GRID: usize = 9;

/// The most contacts a redock may need at the worst law; a design beyond it is an error.
pub const MAX_REDOCK_CONTACTS: u8 = 6;

/// Rebounds in a row a plan with a redock allows (the built-in plans): the first attempt's, a
/// re-hit before the recovery is clear, and the press's contacts up to [`MAX_REDOCK_CONTACTS`].
pub const REDOCK_MAX_REBOUNDS: u8 = 2 + MAX_REDOCK_CONTACTS;

/// A designed redock: the press and what it achieves on the worst law of the intervals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RedockDesign<T> {
    /// The press's acceleration towards the wall, m/s^2.
    pub accel: T,
    /// The press's largest rate, m/s: the first contact's speed.
    pub rate: T,
    /// The largest inelastic threshold over the compliance box, `F_X / (M alpha_V_dot)`, 1/s.
    pub worst_threshold: T,
    /// Where it is: `(k_e, k_d)`.
    pub worst_law: (T, T),
    /// The nominal law's threshold, 1/s.
    pub nominal_threshold: T,
    /// The contact that docks on the worst law (1: the first).
    pub contacts: u8,
    /// That contact's predicted speed, m/s.
    pub docking_speed: T,
    /// That contact's predicted `F_X / (M alpha_V_dot)`, 1/s.
    pub docking_ratio: T,
}

/// The threshold `F_X / (M alpha_V_dot)` of the law `(k_e, k_d)`, with its own impact window;
/// `None` for a law whose window or threshold does not exist.
fn threshold_of<T: Real>(params: &Params<T>, stiffness: T, damping: T) -> Option<T> {
    let law = Params {
        impact_stiffness: stiffness,
        impact_damping: damping,
        mass: T::ONE,
        ..*params
    };
    let window = law.derived_impact_window()?;
    inelastic_threshold(&Params {
        impact_window: window,
        ..law
    })
}

/// Designs the redock over the compliance and mass intervals (module docs).
///
/// # Errors
/// [`DesignError::Invalid`] for a spec out of range or a box without a threshold;
/// [`DesignError::RedockUnreachable`] when no contact up to [`MAX_REDOCK_CONTACTS`] docks on the
/// worst law, with the best ratio reached.
pub fn design_redock<T: Real>(
    params: &Params<T>,
    intervals: &Intervals<T>,
    spec: &ApproachSpec<T>,
) -> Result<RedockDesign<T>, DesignError<T>> {
    let positive = |v: T| v.is_finite() && v > T::ZERO;
    if !(positive(spec.redock_accel) && positive(spec.redock_rate)) {
        return Err(DesignError::Invalid(
            "redock_accel and redock_rate must be positive",
        ));
    }
    let restitution = spec.redock_restitution;
    if !(restitution.is_finite() && restitution > T::ZERO && restitution < T::ONE) {
        return Err(DesignError::Invalid("redock_restitution must be in (0, 1)"));
    }
    let nominal_threshold = threshold_of(params, params.impact_stiffness, params.impact_damping)
        .ok_or(DesignError::Invalid(
            "the nominal law has no inelastic threshold",
        ))?;
    let (stiffness, damping) = (intervals.impact_stiffness, intervals.impact_damping);
    let step = T::ONE / T::lit((REDOCK_GRID - 1) as f64);
    let mut worst = (
        nominal_threshold,
        (params.impact_stiffness, params.impact_damping),
    );
    for i in 0..REDOCK_GRID {
        let k_e = stiffness.at(T::lit(i as f64) * step);
        for j in 0..REDOCK_GRID {
            let k_d = damping.at(T::lit(j as f64) * step);
            let threshold = threshold_of(params, k_e, k_d).ok_or(DesignError::Invalid(
                "a law of the compliance intervals has no inelastic threshold",
            ))?;
            if threshold > worst.0 {
                worst = (threshold, (k_e, k_d));
            }
        }
    }
    let (worst_threshold, worst_law) = worst;
    let target = spec.margin * worst_threshold;
    let drag = params.ram_drag / intervals.mass.upper;
    let mut speed = spec.redock_rate;
    let mut ratio = drag;
    for contact in 1..=MAX_REDOCK_CONTACTS {
        if contact > 1 {
            speed *= restitution;
            ratio = spec.redock_accel / speed + drag;
        }
        if ratio >= target {
            return Ok(RedockDesign {
                accel: spec.redock_accel,
                rate: spec.redock_rate,
                worst_threshold,
                worst_law,
                nominal_threshold,
                contacts: contact,
                docking_speed: speed,
                docking_ratio: ratio,
            });
        }
    }
    Err(DesignError::RedockUnreachable {
        worst_threshold,
        best_ratio: ratio,
    })
}

/// A lateral phase named `name` that pushes towards the wall at `accel`, up to `rate` if given,
/// from the measured state at the height it has; a rebound goes to phase `rebound`.
const fn push<T: Copy>(
    name: &'static str,
    accel: T,
    rate: Option<T>,
    rebound: PhaseId,
) -> Phase<T> {
    Phase::new(
        name,
        Shape::Lateral {
            height: Source::Keep,
        },
        Source::Measured,
        Source::Measured,
        Primitive::Accelerate {
            accel,
            until_rate: rate,
        },
    )
    .on(Trigger::Rebound, Next::Phase(rebound))
}

/// The redock's first phase: from where the vehicle is, towards the wall at `accel` up to `rate`
/// (reached far from the wall), at the height it has; its first contact's rebound goes to the
/// press, phase `press`. The plan adds where a docking goes.
#[must_use]
pub const fn creep<T: Copy>(accel: T, rate: T, press: PhaseId) -> Phase<T> {
    push("creep", accel, Some(rate), press)
}

/// The redock's press, phase `me` of its plan: from the measured state (after a rebound the
/// vehicle moves away from the wall), towards the wall at `accel` with no rate limit, so that it
/// comes back at the speed it left with the push on (no ramp of the pitch near the wall, which
/// would swing the contact point into it); a rebound starts it again. The plan adds where a
/// docking goes.
#[must_use]
pub const fn press<T: Copy>(accel: T, me: PhaseId) -> Phase<T> {
    push("press", accel, None, me)
}

/// The slow rotation of [`level`] and [`tilt`], towards the wall: `(rad/s^2, rad/s)` (level
/// negates it).
pub const SLOW_ROTATION: (f64, f64) = (0.5, 0.05);

/// How far below the slide pitch a docking may arrive and still slide at once, rad: below it,
/// [`level`] hands over to [`tilt`].
pub const TILT_BAND: f64 = 0.01;

/// On the wall after a docking: rotate away from the wall, slowly, down to `pitch` and slide
/// (phase `slide`); a docking that arrived more than [`TILT_BAND`] below it tilts up first
/// (phase `tilt`), since the slide presses the wall with about `M g sin(pitch)`: a press's
/// docking arrives nearly level, and slid there an outward wind lifts it off. `band` is
/// `pitch - TILT_BAND`; `(accel, rate)` the rotation's law (negative: away from the wall).
/// A docking that does not hold (a press's contact at almost no push on a law that docks at any
/// push, released before the pitch turns towards the wall) presses again (phase `press`).
#[must_use]
pub const fn level<T: Real>(
    pitch: T,
    band: T,
    (accel, rate): (T, T),
    (tilt, slide, press): (PhaseId, PhaseId, PhaseId),
) -> Phase<T> {
    rotate_slowly("level", (accel, rate), press)
        .on(Trigger::ValueBelow(band), Next::Phase(tilt))
        .on(Trigger::ValueBelow(pitch), Next::Phase(slide))
}

/// After a docking that arrived below the slide pitch ([`level`]): rotate towards the wall,
/// slowly, up to `pitch` and slide (phase `slide`). `(accel, rate)` is the rotation's law
/// (positive: towards the wall). A docking that does not hold presses again (phase `press`), as
/// in [`level`].
#[must_use]
pub const fn tilt<T: Real>(
    pitch: T,
    (accel, rate): (T, T),
    (slide, press): (PhaseId, PhaseId),
) -> Phase<T> {
    rotate_slowly("tilt", (accel, rate), press).on(Trigger::ValueAbove(pitch), Next::Phase(slide))
}

/// A `rotate` phase named `name` from the measured pitch at rest, at `accel` up to `rate`; a lost
/// contact goes to phase `press`.
const fn rotate_slowly<T: Real>(
    name: &'static str,
    (accel, rate): (T, T),
    press: PhaseId,
) -> Phase<T> {
    Phase::new(
        name,
        Shape::Rotate {
            height: Source::Measured,
        },
        Source::Measured,
        Source::Given(T::ZERO),
        Primitive::Accelerate {
            accel,
            until_rate: Some(rate),
        },
    )
    .on(Trigger::ContactLost, Next::Phase(press))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_box_docks_at_the_third_contact_of_the_press() {
        let params = Params::<f64>::paper_nominal();
        let intervals = Intervals::around(&params);
        let design = design_redock(&params, &intervals, &ApproachSpec::standard()).unwrap();
        // The stiffest, least damped corner; 20.37 N s/m at 1.5 kg.
        assert_eq!(design.worst_law, (2400.0, 25.0));
        assert!((design.worst_threshold * 1.5 - 20.37).abs() < 0.01);
        assert!((design.nominal_threshold * 1.5 - 2.2547).abs() < 1e-3);
        assert_eq!(design.contacts, 3);
        assert!(design.docking_ratio >= 1.25 * design.worst_threshold);
    }

    #[test]
    fn a_box_beyond_the_press_is_an_error_with_the_best_ratio() {
        let params = Params::<f64>::paper_nominal();
        let intervals = Intervals::around(&params);
        let spec = ApproachSpec {
            redock_accel: 0.01,
            ..ApproachSpec::standard()
        };
        match design_redock(&params, &intervals, &spec) {
            Err(DesignError::RedockUnreachable {
                worst_threshold,
                best_ratio,
            }) => {
                assert!(best_ratio < 1.25 * worst_threshold);
                assert!(best_ratio > 0.0);
            }
            other => panic!("expected RedockUnreachable, got {other:?}"),
        }
        let spec = ApproachSpec {
            redock_restitution: 1.0,
            ..ApproachSpec::standard()
        };
        assert_eq!(
            design_redock(&params, &intervals, &spec),
            Err(DesignError::Invalid("redock_restitution must be in (0, 1)"))
        );
    }
}
