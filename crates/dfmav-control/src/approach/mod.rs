//! The docking approach designed from the impact model, and the `robust` plan built on it.
//!
//! # Why an exponential approach
//! An impact docks when `F_X / alpha_V_dot` is above the restitution law's threshold
//! ([`dfmav_model::inelastic_threshold`], 2.2547 N s/m for the defaults). In free flight the
//! lateral force tracks the reference `F_X ~ M x*'' + lambda_x x*'`, so the ratio at contact is
//! about `M a / v + lambda_x`. With a constant push acceleration the speed grows with the distance
//! travelled and the ratio falls: a wall further away is hit elastically. The approach here keeps
//! `a / v` constant instead: [`Primitive::Exponential`](crate::Primitive::Exponential),
//! `rho'' = k rho'`, whose rate grows linearly with distance, `rho' = k (rho - rho_inf)`. Then `F_X / v = M k + lambda` wherever the
//! wall is, and the speed at the far end of the interval exceeds the one at the near end by only
//! `k (alpha_U - alpha_L)`, the least any law with a ratio above the threshold can achieve
//! (`a >= k v` everywhere forces `dv/dx >= k`).
//!
//! The closed loop inherits the shape: for a linear loop with unit static gain, the response to
//! `rho_inf + A exp(k t)` is `rho_inf + H(k) A exp(k t)`, so the vehicle also moves with
//! `xdot = k (x - rho_inf)`: the same speed at the same place as the reference, lag or not, and
//! `xddot / xdot = k`. The drag mismatch only changes `H(k)`.
//!
//! # The prediction
//! Only what the controller knows is used: `[alpha_L, alpha_U]`, `alpha_nom`, the nominal model
//! (`M`, `lambda_x0`, the arm geometry) and the restitution law. For a wall at `w`, with the
//! reference's own pitch `theta* = atan(n / (M g))`, `n = (M k + lambda_x0) v`:
//!
//! ```text
//! x_c   = w - l_V cos(theta* + gamma_M)                 centre of mass at contact
//! v     = k (x_c - rho_inf)                             contact speed of the centre of mass
//! theta*' = k n M g / (n^2 + (M g)^2)                   (n' = k n)
//! alpha_V_dot = v - l_V sin(theta* + gamma_M) theta*'   contact point speed
//! ratio = n / alpha_V_dot
//! ```
//!
//! solved by six fixed-point passes on `theta*` (the coupling is weak: `theta*` is a few
//! degrees). The prediction is conservative in the drag: the plant's `lambda_x` (1.0) above the
//! nominal 0.5 raises the real ratio.
//!
//! # The design
//! [`design_approach`] picks the smallest gain `k` whose predicted ratio is at least
//! `margin x threshold` at both ends of the interval (64 bisections), then places `rho_inf` so
//! that the near end is hit at `near_contact_speed`, and checks the far end's speed against
//! `max_contact_speed` less `wind_allowance` (the lag under a wind, see the field). The margin
//! holds for every mass of the interval (the heaviest is the worst). It fails with the best
//! reachable values when both cannot hold. It runs once, when the plan is built; the tick only
//! samples the resulting law. The compliance interval is not the first approach's: on its
//! stiffest, least damped law a first contact docks only from a few millimetres (module
//! `redock`); the plan's redock is designed for it ([`design_redock`]).

use core::fmt;

use dfmav_model::{ArmAngle, Intervals, Params, Real, inelastic_threshold};

mod redock;
mod robust;

pub use redock::{
    MAX_REDOCK_CONTACTS, REDOCK_GRID, REDOCK_MAX_REBOUNDS, RedockDesign, SLOW_ROTATION, TILT_BAND,
    creep, design_redock, level, press, tilt,
};
pub use robust::{ROBUST_PHASES, robust_phase, robust_plan};

/// What the designed approach must achieve, and the transit that brings the vehicle to it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachSpec<T> {
    /// Required `F_X / alpha_V_dot` at the first impact over the inelastic threshold, >= 1
    /// (1.25: the issue's 25 % margin).
    pub margin: T,
    /// Largest predicted speed of the centre of mass at contact (at least the contact point's
    /// `alpha_V_dot`) for a wall in `[alpha_L, alpha_U]`, m/s (0.47: the paper plan's inelastic
    /// dockings at up to 0.53 m/s slide; 0.65 m/s and above did not).
    pub max_contact_speed: T,
    /// Headroom kept between the predicted far-end speed and `max_contact_speed` for a wind,
    /// m/s (0.06). The prediction has no wind; an outward wind makes the vehicle lag its
    /// reference, and the lagging vehicle meets the wall where the exponential reference is
    /// already faster, by `k` times the lag: on the realistic sweep's 1000 draws (constant
    /// winds up to 0.3 N, a 0.3 N gust, turbulence) the contact was up to 0.05 m/s faster than
    /// predicted.
    pub wind_allowance: T,
    /// Predicted speed of the centre of mass at contact at the near end `alpha_L`, m/s, above
    /// `start_rate` (0.09: the growth then starts `(0.09 - 0.02) / k`, about 0.05 m, before the
    /// near end; 0.16 left no room for `wind_allowance`).
    pub near_contact_speed: T,
    /// The rate the exponential growth starts from, m/s, > 0 (0.02). It is also the speed of
    /// the coast before it.
    pub start_rate: T,
    /// The transit: cruise speed towards the wall, m/s (0.5).
    pub cruise_rate: T,
    /// The transit: acceleration and braking magnitude, m/s^2 (0.5).
    pub cruise_accel: T,
    /// Coast at `start_rate` between the braking and the growth, so that the braking's transient
    /// has decayed, s (2.5; the hover mode's decay rate is 2.5 1/s).
    pub settle_time: T,
    /// Distance past the far end's contact point after which the growth stops and the law
    /// coasts, m (0.15: walls up to 0.15 m beyond `alpha_U` still meet the growth, at a contact
    /// speed above `max_contact_speed`; past it the lagging vehicle overshoots the capped rate).
    pub overrun: T,
    /// Distance past the far end's contact point at which the approach gives up: no wall, a
    /// [`FaultKind::WallNotFound`](crate::FaultKind::WallNotFound), m (0.3).
    pub give_up: T,
    /// The slide's largest pitch, rad (0.05). It presses the wall with about `M g sin` of it
    /// (0.74 N), what keeps the contact through an outward wind of 0.3 N with turbulence and
    /// noise on top: at 0.035 rad (the paper plan's docking pitch) 15 % of the realistic sweep's
    /// draws with a wind beyond -0.2 N kept it. A faster docking
    /// arrives tilted further into the wall (about 0.1 rad at `alpha_U`); in VI the wall force,
    /// and with it the Coulomb friction, grows with the pitch, and a 0.1 m/s slide at 0.09 rad
    /// runs away to the geometry limit with 30 % more friction. After docking the vehicle rotates
    /// away from the wall down to this pitch first, which only presses `P_V1` harder meanwhile.
    pub slide_pitch: T,
    /// The redock's push towards the wall after a rebound, m/s^2 (0.5: about 0.75 N, a tilt of
    /// 3 deg). See [`design_redock`].
    pub redock_accel: T,
    /// The redock's largest rate, m/s (0.05): its first contact's speed.
    pub redock_rate: T,
    /// The largest restitution `c_R_bar` the redock is designed for (0.7; the paper's 0.5 +
    /// 40 %): the controller is not told an interval for it.
    pub redock_restitution: T,
}

impl<T: Real> ApproachSpec<T> {
    /// The defaults listed on each field.
    #[must_use]
    pub fn standard() -> Self {
        Self {
            margin: T::lit(1.25),
            max_contact_speed: T::lit(0.47),
            wind_allowance: T::lit(0.06),
            near_contact_speed: T::lit(0.09),
            start_rate: T::lit(0.02),
            cruise_rate: T::lit(0.5),
            cruise_accel: T::lit(0.5),
            settle_time: T::lit(2.5),
            overrun: T::lit(0.15),
            give_up: T::lit(0.3),
            slide_pitch: T::lit(0.05),
            redock_accel: T::lit(0.5),
            redock_rate: T::lit(0.05),
            redock_restitution: T::lit(0.7),
        }
    }
}

impl<T: Real> Default for ApproachSpec<T> {
    fn default() -> Self {
        Self::standard()
    }
}

/// The predicted first impact against a wall.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImpactPrediction<T> {
    /// The wall position, m.
    pub wall: T,
    /// `F_X / alpha_V_dot`, N s/m.
    pub ratio: T,
    /// `alpha_V_dot`, the contact point's speed, m/s.
    pub contact_speed: T,
    /// `F_X`, N.
    pub lateral_force: T,
    /// The centre of mass's speed, m/s.
    pub speed: T,
}

/// A designed approach: the exponential law and where it starts and ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachDesign<T> {
    /// The restitution law's inelastic threshold, N s/m.
    pub threshold: T,
    /// `k = rho'' / rho'`, 1/s.
    pub gain: T,
    /// `rho_inf`, the law's asymptote in the past (where the rate would be zero), m.
    pub origin: T,
    /// Rate at the growth's start, m/s.
    pub start_rate: T,
    /// Rate at which the growth stops, m/s.
    pub until_rate: T,
    /// `alpha_nom - rho` at which the growth starts, m.
    pub start_distance: T,
    /// `alpha_nom - rho` at which the transit brakes from the cruise to `start_rate`, m.
    pub brake_distance: T,
    /// `alpha_nom - rho` (negative: past the nominal wall) at which the approach gives up, m.
    pub give_up_distance: T,
    /// The prediction at `alpha_L`.
    pub near: ImpactPrediction<T>,
    /// The prediction at `alpha_U`.
    pub far: ImpactPrediction<T>,
    /// The redock after a rebound.
    pub redock: RedockDesign<T>,
}

/// Why [`design_approach`] failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DesignError<T> {
    /// A number of the spec or of the parameters is out of range (named).
    Invalid(&'static str),
    /// The margin and the speed bound cannot both hold; the best reachable values.
    Unreachable {
        /// The largest margin reachable with `max_contact_speed`.
        best_margin: T,
        /// The smallest `max_contact_speed` reachable with `margin` (the far-end speed and the
        /// wind allowance), m/s.
        best_max_speed: T,
    },
    /// The design exists but would not fly (issue 19's reproducers 2 and 3): its gain or a
    /// predicted contact-point speed is not positive and finite, or the approach from the start
    /// rate to the far end of the interval would take longer than [`MAX_APPROACH_TIME`] s (the
    /// impact law's inelastic threshold is too low for the margin to set the gain).
    NotFlyable {
        /// The gain `k`, 1/s.
        gain: T,
        /// The impact law's inelastic threshold, N s/m.
        threshold: T,
        /// The predicted contact-point speeds at the near and the far end of the interval, m/s.
        contact_speeds: (T, T),
        /// From the start rate to the far end's contact, s.
        approach_time: T,
    },
    /// No contact of the redock up to [`MAX_REDOCK_CONTACTS`] docks on the worst law of the
    /// compliance intervals with the margin.
    RedockUnreachable {
        /// The worst law's threshold `F_X / (M alpha_V_dot)`, 1/s.
        worst_threshold: T,
        /// The largest ratio the redock reaches, 1/s.
        best_ratio: T,
    },
}

/// The longest approach a design may take from its start rate to the far end of the wall
/// interval, s.
pub const MAX_APPROACH_TIME: f64 = 20.0;

impl<T: Real> fmt::Display for DesignError<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid(what) => write!(f, "approach design: {what}"),
            Self::Unreachable {
                best_margin,
                best_max_speed,
            } => write!(
                f,
                "approach design: the margin and the largest contact speed cannot both hold over \
                 the wall interval; reachable: margin {:.3} at the given speed, or a largest \
                 contact speed of {:.3} m/s at the given margin",
                best_margin.to_f64(),
                best_max_speed.to_f64()
            ),
            Self::NotFlyable {
                gain,
                threshold,
                contact_speeds: (near, far),
                approach_time,
            } => {
                write!(
                    f,
                    "approach design: it would not fly: gain {:.3e} 1/s, predicted contact-point \
                     speeds {:.3} and {:.3} m/s at the near and the far end of the wall \
                     interval, ",
                    gain.to_f64(),
                    near.to_f64(),
                    far.to_f64(),
                )?;
                // No time at all when the far end is never reached (a speed that is not positive);
                // a crawl's in powers of ten.
                let time = approach_time.to_f64();
                if time.is_finite() && time.abs() < 1e4 {
                    write!(f, "{time:.1} s")?;
                } else if time.is_finite() {
                    write!(f, "{time:.2e} s")?;
                } else {
                    f.write_str("no finite time")?;
                }
                write!(
                    f,
                    " from the start rate to the far end (at most {MAX_APPROACH_TIME} s); the \
                     impact law's inelastic threshold is {:.4} N s/m (vehicle.impact_stiffness, \
                     vehicle.impact_damping)",
                    threshold.to_f64()
                )
            }
            Self::RedockUnreachable {
                worst_threshold,
                best_ratio,
            } => write!(
                f,
                "redock design: no contact up to the {MAX_REDOCK_CONTACTS}th docks on the worst \
                 law of the compliance intervals (threshold {:.3} 1/s, F_X / (M alpha_V_dot)); \
                 reachable: {:.3} 1/s (plan.approach.redock_accel, redock_rate, \
                 redock_restitution, uncertainty.*_spread)",
                worst_threshold.to_f64(),
                best_ratio.to_f64()
            ),
        }
    }
}

/// Fixed-point passes of the contact prediction (the pitch couples weakly into the contact
/// point).
const PREDICTION_PASSES: usize = 6;
/// Bisections of the gain.
const GAIN_BISECTIONS: usize = 64;

/// The predicted first impact of an exponential approach with gain `gain` and asymptote
/// `origin` against a wall at `wall` (see the module docs).
#[must_use]
pub fn predict<T: Real>(params: &Params<T>, gain: T, origin: T, wall: T) -> ImpactPrediction<T> {
    let m = params.mass;
    let weight = m * params.gravity;
    let slope = m * gain + params.ram_drag;
    let mut theta = T::ZERO;
    let mut speed = T::ZERO;
    for _ in 0..PREDICTION_PASSES {
        let arm = ArmAngle::at(params, theta);
        speed = gain * (wall - params.arm_length * arm.cos - origin);
        theta = (slope * speed).atan2(weight);
    }
    let n = slope * speed;
    let pitch_rate = gain * n * weight / (n * n + weight * weight);
    let arm = ArmAngle::at(params, theta);
    let contact_speed = speed - params.arm_length * arm.sin * pitch_rate;
    ImpactPrediction {
        wall,
        ratio: n / contact_speed,
        contact_speed,
        lateral_force: n,
        speed,
    }
}

/// Designs the approach for the controller's wall interval `[alpha_L, alpha_U]`
/// ([`Intervals::wall_position`]) from its nominal parameters.
///
/// # Errors
/// [`DesignError::Invalid`] for a spec or parameter out of range, [`DesignError::Unreachable`]
/// (with the best reachable margin and speed) when the margin and the speed bound conflict.
///
/// # Example
/// ```
/// use dfmav_control::approach::{ApproachSpec, design_approach};
/// use dfmav_model::{Intervals, Params};
/// let params = Params::<f64>::paper_nominal();
/// let intervals = Intervals::around(&params);
/// let design = design_approach(&params, &intervals, &ApproachSpec::standard()).unwrap();
/// assert!(design.near.ratio >= 1.25 * design.threshold);
/// assert!(design.far.ratio >= 1.25 * design.threshold);
/// assert!(design.far.speed <= 0.47);
/// ```
pub fn design_approach<T: Real>(
    params: &Params<T>,
    intervals: &Intervals<T>,
    spec: &ApproachSpec<T>,
) -> Result<ApproachDesign<T>, DesignError<T>> {
    check(params, intervals, spec)?;
    let redock = design_redock(params, intervals, spec)?;
    let wall = intervals.wall_position;
    let threshold =
        inelastic_threshold(params).ok_or(DesignError::Invalid("no inelastic threshold"))?;
    let target = spec.margin * threshold;
    // For a gain, the asymptote that puts the near-end contact at `near_contact_speed`
    // (`speed = k (x_c - origin)`); the contact point barely depends on the origin, through the
    // pitch, so three passes pin it.
    let origin_for = |gain: T| {
        let mut origin = wall.lower
            - params.arm_length * params.arm_angle.cos()
            - spec.near_contact_speed / gain;
        for _ in 0..3 {
            let near = predict(params, gain, origin, wall.lower);
            let contact_x = origin + near.speed / gain;
            origin = contact_x - spec.near_contact_speed / gain;
        }
        origin
    };
    let at = |gain: T| {
        let origin = origin_for(gain);
        let near = predict(params, gain, origin, wall.lower);
        let far = predict(params, gain, origin, wall.upper);
        (origin, near, far)
    };
    // The mass interval: the ratio over the threshold is `(k + lambda_x0 / M) / T` (the
    // threshold scales with the mass), least for the heaviest vehicle; the speeds do not depend
    // on it (the closed loop keeps the reference's shape).
    let heavy = Params {
        mass: intervals.mass.upper.max(params.mass),
        ..*params
    };
    let heavy_threshold =
        inelastic_threshold(&heavy).ok_or(DesignError::Invalid("no inelastic threshold"))?;
    let worst = |gain: T| {
        let (origin, near, far) = at(gain);
        let nominal = near.ratio.min(far.ratio);
        let heavy_ratio = predict(&heavy, gain, origin, wall.lower)
            .ratio
            .min(predict(&heavy, gain, origin, wall.upper).ratio);
        (
            nominal.min(heavy_ratio * threshold / heavy_threshold),
            far.speed,
        )
    };
    // Smallest gain with the margin: the ratio grows with the gain (M k + lambda_x0).
    let high_gain = T::lit(100.0);
    if worst(high_gain).0 < target {
        return Err(DesignError::Invalid(
            "the margin is beyond any gain up to 100 1/s",
        ));
    }
    let (mut low, mut high) = (T::ZERO, high_gain);
    for _ in 0..GAIN_BISECTIONS {
        let middle = T::HALF * (low + high);
        if worst(middle).0 >= target {
            high = middle;
        } else {
            low = middle;
        }
    }
    let gain = high;
    let (origin, near, far) = at(gain);
    let speed_bound = spec.max_contact_speed - spec.wind_allowance;
    if far.speed > speed_bound {
        // The largest gain whose far-end speed meets the bound gives the best margin.
        let (mut low, mut high) = (T::ZERO, gain);
        for _ in 0..GAIN_BISECTIONS {
            let middle = T::HALF * (low + high);
            if worst(middle).1 <= speed_bound {
                low = middle;
            } else {
                high = middle;
            }
        }
        return Err(DesignError::Unreachable {
            best_margin: worst(low).0 / threshold,
            best_max_speed: far.speed + spec.wind_allowance,
        });
    }
    lay_out(params, spec, threshold, gain, (origin, near, far), redock)
}

/// The spec's and the parameters' own ranges, checked before any design.
fn check<T: Real>(
    params: &Params<T>,
    intervals: &Intervals<T>,
    spec: &ApproachSpec<T>,
) -> Result<(), DesignError<T>> {
    let wall = intervals.wall_position;
    let positive = |v: T| v.is_finite() && v > T::ZERO;
    let checks = [
        (
            spec.margin >= T::ONE && spec.margin.is_finite(),
            "margin must be at least 1",
        ),
        (
            positive(spec.max_contact_speed),
            "max_contact_speed must be positive",
        ),
        (
            spec.wind_allowance.is_finite()
                && spec.wind_allowance >= T::ZERO
                && spec.wind_allowance < spec.max_contact_speed,
            "wind_allowance must be in [0, max_contact_speed)",
        ),
        (
            positive(spec.start_rate) && spec.near_contact_speed > spec.start_rate,
            "near_contact_speed must exceed start_rate > 0",
        ),
        (
            spec.near_contact_speed.is_finite()
                && spec.near_contact_speed < spec.max_contact_speed - spec.wind_allowance,
            "near_contact_speed must be below max_contact_speed - wind_allowance",
        ),
        (
            positive(spec.cruise_rate) && spec.cruise_rate > spec.start_rate,
            "cruise_rate must exceed start_rate",
        ),
        (positive(spec.cruise_accel), "cruise_accel must be positive"),
        (
            spec.settle_time.is_finite() && spec.settle_time >= T::ZERO,
            "settle_time must not be negative",
        ),
        (
            spec.overrun.is_finite() && spec.overrun >= T::ZERO && spec.give_up > spec.overrun,
            "give_up must exceed overrun >= 0",
        ),
        (
            wall.lower.is_finite() && wall.upper.is_finite() && wall.upper >= wall.lower,
            "the wall interval is empty",
        ),
        (
            spec.slide_pitch.is_finite()
                && spec.slide_pitch > -params.arm_angle
                && spec.slide_pitch < params.flap_arm_angle,
            "slide_pitch must be inside (-gamma_M, gamma_F)",
        ),
    ];
    for (ok, what) in checks {
        if !ok {
            return Err(DesignError::Invalid(what));
        }
    }
    Ok(())
}

/// The plan's distances and rates from the designed gain and asymptote: where the brake, the
/// approach and the give-up point sit along the way to the nominal wall.
fn lay_out<T: Real>(
    params: &Params<T>,
    spec: &ApproachSpec<T>,
    threshold: T,
    gain: T,
    (origin, near, far): (T, ImpactPrediction<T>, ImpactPrediction<T>),
    redock: RedockDesign<T>,
) -> Result<ApproachDesign<T>, DesignError<T>> {
    let far_contact_x = origin + far.speed / gain;
    let until_rate = gain * (far_contact_x + spec.overrun - origin);
    let start_x = origin + spec.start_rate / gain;
    let settle_x = start_x - spec.start_rate * spec.settle_time;
    let brake = (spec.cruise_rate * spec.cruise_rate - spec.start_rate * spec.start_rate)
        / (T::TWO * spec.cruise_accel);
    let nominal = params.wall_position;
    let design = ApproachDesign {
        threshold,
        gain,
        origin,
        start_rate: spec.start_rate,
        until_rate,
        start_distance: nominal - start_x,
        brake_distance: nominal - (settle_x - brake),
        give_up_distance: nominal - (far_contact_x + spec.give_up),
        near,
        far,
        redock,
    };
    let finite = [
        design.gain,
        design.origin,
        design.until_rate,
        design.start_distance,
        design.brake_distance,
        design.give_up_distance,
    ]
    .into_iter()
    .all(Real::is_finite);
    if !finite {
        return Err(DesignError::Invalid("the design is not finite"));
    }
    // The CoM speed grows as `start_rate exp(k t)` from the approach's start.
    let approach_time = (far.speed / spec.start_rate).ln() / gain;
    let positive = |v: T| v.is_finite() && v > T::ZERO;
    let flies = positive(gain)
        && positive(near.contact_speed)
        && positive(far.contact_speed)
        && approach_time.is_finite()
        && approach_time <= T::lit(MAX_APPROACH_TIME);
    if flies {
        Ok(design)
    } else {
        Err(DesignError::NotFlyable {
            gain,
            threshold,
            contact_speeds: (near.contact_speed, far.contact_speed),
            approach_time,
        })
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::string::ToString;

    use super::*;

    /// The paper's nominal set and its default intervals.
    fn paper() -> (Params<f64>, Intervals<f64>) {
        let params = Params::paper_nominal();
        (params, Intervals::around(&params))
    }

    #[test]
    fn the_standard_design_meets_its_spec_over_the_interval() {
        let (params, intervals) = paper();
        let spec = ApproachSpec::standard();
        let design = design_approach(&params, &intervals, &spec).unwrap();
        assert!((design.threshold - 2.2547).abs() < 1e-4);
        for k in 0..=20 {
            let wall = intervals.wall_position.at(k as f64 / 20.0);
            let p = predict(&params, design.gain, design.origin, wall);
            assert!(p.ratio >= 1.25 * design.threshold - 1e-9, "{p:?}");
            assert!(
                p.speed <= spec.max_contact_speed - spec.wind_allowance + 1e-9,
                "{p:?}"
            );
        }
        assert!((design.near.speed - spec.near_contact_speed).abs() < 1e-3);
        // The gain is the least that meets the margin for every mass of the interval: the
        // heaviest vehicle at the near or far end sits on it, the nominal one above it.
        let worst = design.near.ratio.min(design.far.ratio);
        assert!(worst / design.threshold > 1.25 + 1e-3, "{worst}");
        let heavy = Params {
            mass: intervals.mass.upper,
            ..params
        };
        let heavy_threshold = inelastic_threshold(&heavy).unwrap();
        let heavy_worst = [intervals.wall_position.lower, intervals.wall_position.upper]
            .map(|wall| predict(&heavy, design.gain, design.origin, wall).ratio)
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        assert!((heavy_worst / heavy_threshold - 1.25).abs() < 1e-9);
        // The order along the way: brake, growth, walls, give up.
        assert!(design.brake_distance > design.start_distance);
        let far_contact = design.origin + design.far.speed / design.gain;
        let give_up = params.wall_position - design.give_up_distance;
        assert!((give_up - far_contact - spec.give_up).abs() < 1e-12);
        let (plan, _) = robust_plan(&params, &intervals, &spec).unwrap();
        assert_eq!(plan.validate(), Ok(()));
        let params32 = Params::<f32>::paper_nominal();
        let intervals32 = Intervals::around(&params32);
        let (plan32, _) = robust_plan(&params32, &intervals32, &ApproachSpec::standard()).unwrap();
        assert_eq!(plan32.validate(), Ok(()));
    }

    #[test]
    fn a_wall_the_design_cannot_fly_is_refused_with_why() {
        let spec = ApproachSpec::standard();
        let (paper, intervals) = paper();
        // Issue 19's reproducer 2: a law whose threshold is so low that the margin no longer sets
        // the gain, and the approach would crawl until the run's end.
        let crawl = Params::<f64> {
            impact_damping: 62.5,
            ..paper
        };
        let Err(DesignError::NotFlyable {
            gain,
            approach_time,
            threshold,
            ..
        }) = design_approach(&crawl, &intervals, &spec)
        else {
            panic!("the crawl is refused")
        };
        assert!(threshold < 0.2, "{threshold}");
        assert!(approach_time > MAX_APPROACH_TIME, "{gain} {approach_time}");
        let message = design_approach(&crawl, &intervals, &spec)
            .unwrap_err()
            .to_string();
        assert!(message.contains("would not fly") && message.contains("impact_damping"));
        // Reproducer 3: a law whose design predicts negative contact speeds.
        let backwards = Params::<f64> {
            impact_stiffness: 1200.0,
            impact_damping: 25.0,
            ..paper
        };
        let Err(DesignError::NotFlyable {
            contact_speeds: (near, far),
            ..
        }) = design_approach(&backwards, &intervals, &spec)
        else {
            panic!("negative contact speeds are refused")
        };
        assert!(near <= 0.0 || far <= 0.0, "{near} {far}");
        // The paper's law flies, well inside the bound.
        let design = design_approach(&paper, &intervals, &spec).unwrap();
        let time = (design.far.speed / spec.start_rate).ln() / design.gain;
        assert!(time > 0.0 && time < MAX_APPROACH_TIME / 4.0, "{time}");
    }

    #[test]
    fn an_unreachable_spec_states_the_best_values() {
        let (params, intervals) = paper();
        let spec = ApproachSpec {
            margin: 2.0,
            max_contact_speed: 0.4,
            ..ApproachSpec::standard()
        };
        let Err(DesignError::Unreachable {
            best_margin,
            best_max_speed,
        }) = design_approach(&params, &intervals, &spec)
        else {
            panic!("the spec conflicts")
        };
        assert!(best_margin > 1.0 && best_margin < 2.0, "{best_margin}");
        assert!(best_max_speed > 0.4, "{best_max_speed}");
        // Each best value is reachable on its own.
        let at_margin = ApproachSpec {
            max_contact_speed: best_max_speed * 1.001,
            ..spec
        };
        assert!(design_approach(&params, &intervals, &at_margin).is_ok());
        let at_speed = ApproachSpec {
            margin: best_margin * 0.999,
            ..spec
        };
        assert!(design_approach(&params, &intervals, &at_speed).is_ok());
        let message = DesignError::Unreachable {
            best_margin,
            best_max_speed,
        }
        .to_string();
        assert!(message.contains("reachable"), "{message}");
    }
}
