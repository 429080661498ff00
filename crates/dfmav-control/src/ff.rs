//! The free-flight controller (17)-(18), as corrected in SPEC 8 / 12.

use dfmav_model::{Attitude, FreeFlightReference, Input, Pitch, Real, State};

/// Gains of the free-flight controller (17)-(18).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeFlightGains<T> {
    /// `k_1`, vertical position gain, N/m. SPEC 8: 10.
    pub height_gain: T,
    /// `k_2`, vertical speed gain, N s/m. SPEC 8: 10.
    pub height_rate_gain: T,
    /// `K_P`, attitude loop gain. SPEC 8: 10 (the paper's 3.5 limit-cycles).
    pub attitude_gain: T,
    /// `K_D`, attitude rate weight, s. SPEC 8: 0.2.
    pub attitude_rate_weight: T,
    /// `lambda_1`, saturation level of the position loop, m/s. SPEC 8: `lambda_1* = 1`.
    pub position_level: T,
    /// `lambda_2`, saturation level of the velocity loop (an attitude offset in `tan` units).
    /// SPEC 8: `eps l^2 lambda_1* / 8` = 0.15625.
    pub velocity_level: T,
    /// `K_1`, position loop gain, 1/s. SPEC 8: `eps l` = 0.25.
    pub position_gain: T,
    /// `K_2`, velocity loop gain, s/m. SPEC 8: `eps l^2` = 1.25.
    pub velocity_gain: T,
}

real_fields!(FreeFlightGains {
    height_gain,
    height_rate_gain,
    attitude_gain,
    attitude_rate_weight,
    position_level,
    velocity_level,
    position_gain,
    velocity_gain,
});

/// The tuning recipe of the free-flight controller (paper section 4.3, SPEC 8), by name: the
/// one source of the FF gain defaults (the scenario layer builds its defaults from
/// [`FreeFlightRecipe::standard`]).
///
/// `lambda_1 = lambda_1*`, `lambda_2 = eps l^2 lambda_1* / 8`, `K_i = eps l^i`,
/// `k_1 = k_2 = vertical_gain`.
///
/// # Example
/// ```
/// use dfmav_control::{FreeFlightGains, FreeFlightRecipe};
/// let gains: FreeFlightGains<f64> = FreeFlightRecipe { eps: 0.1, ..FreeFlightRecipe::standard() }.gains();
/// assert!((gains.position_gain - 0.5).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeFlightRecipe<T> {
    /// `eps`, the time-scale separation of the lateral cascade, > 0. SPEC 8: 0.05 (the paper's
    /// 0.5 limit-cycles).
    pub eps: T,
    /// `K_P`, attitude loop gain, > 0. SPEC 8: 10 (the paper's 3.5 limit-cycles).
    pub attitude_gain: T,
    /// `K_D`, attitude rate weight, s, > 0. SPEC 8: 0.2.
    pub attitude_rate_weight: T,
    /// `l`, the recipe's base of `K_i* = l^i`, > 0. SPEC 8: 5.
    pub l: T,
    /// `lambda_1*`, saturation level of the position loop, m/s, > 0. SPEC 8: 1.
    pub position_level: T,
    /// `k_1 = k_2`, vertical gains, N/m and N s/m, > 0. SPEC 8: 10.
    pub vertical_gain: T,
}

impl<T: Real> FreeFlightRecipe<T> {
    /// The project's defaults: `eps = 0.05`, `K_P = 10`, `K_D = 0.2`, `l = 5`, `lambda_1* = 1`,
    /// `k_1 = k_2 = 10` (SPEC 8: damping ratio 0.234 of the slowest lateral mode).
    #[must_use]
    pub fn standard() -> Self {
        Self {
            eps: T::lit(0.05),
            attitude_gain: T::lit(10.0),
            attitude_rate_weight: T::lit(0.2),
            l: T::lit(5.0),
            position_level: T::ONE,
            vertical_gain: T::lit(10.0),
        }
    }

    /// The paper's own gains, `eps = 0.5`, `K_P = 3.5` (section 4.3): kept to document that
    /// they limit-cycle (SPEC 8).
    #[must_use]
    pub fn paper() -> Self {
        Self {
            eps: T::HALF,
            attitude_gain: T::lit(3.5),
            ..Self::standard()
        }
    }

    /// The gains the recipe gives.
    #[must_use]
    pub fn gains(&self) -> FreeFlightGains<T> {
        let Self {
            eps,
            attitude_gain,
            attitude_rate_weight,
            l,
            position_level,
            vertical_gain,
        } = *self;
        FreeFlightGains {
            height_gain: vertical_gain,
            height_rate_gain: vertical_gain,
            attitude_gain,
            attitude_rate_weight,
            position_level,
            velocity_level: eps * l * l * position_level / T::lit(8.0),
            position_gain: eps * l,
            velocity_gain: eps * l * l,
        }
    }
}

impl<T: Real> Default for FreeFlightRecipe<T> {
    fn default() -> Self {
        Self::standard()
    }
}

impl<T: Real> FreeFlightGains<T> {
    /// The gains of [`FreeFlightRecipe::standard`].
    #[must_use]
    pub fn standard() -> Self {
        FreeFlightRecipe::standard().gains()
    }

    /// The gains of [`FreeFlightRecipe::paper`].
    #[must_use]
    pub fn paper() -> Self {
        FreeFlightRecipe::paper().gains()
    }

    /// `true` when every gain is finite and positive.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.to_array()
            .into_iter()
            .all(|g| g.is_finite() && g > T::ZERO)
    }
}

impl<T: Real> Default for FreeFlightGains<T> {
    fn default() -> Self {
        Self::standard()
    }
}

/// The saturation `sigma(s) = s (3 - s^2) / 2` for `|s| < 1`, `sgn(s)` otherwise: C^1, odd,
/// `|sigma'| <= 3/2`, and `|s| < |sigma(s)| < 1` inside (every property listed under (18)).
#[inline]
#[must_use]
pub fn saturation<T: Real>(s: T) -> T {
    if s >= T::ONE {
        T::ONE
    } else if s <= -T::ONE {
        -T::ONE
    } else {
        s * (T::lit(3.0) - s * s) * T::HALF
    }
}

/// The pitch beyond which `1 / cos(theta)` is not used: 80 degrees. The FF law divides by
/// `cos(theta)`; past this the vehicle is tumbling and the thrust command is clamped instead.
const MIN_COS_PITCH: f64 = 0.173_648_177_666_930_35;

/// The FF command before saturation, with the tracking errors it used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeFlightOutput<T> {
    /// The command, already clamped into the input box.
    pub command: Input<T>,
    /// `xi - xi*`.
    pub error: State<T>,
}

/// The FF controller (17)-(18) (SPEC 8):
///
/// ```text
/// u_M = (u_M* cos(theta*) - k_1 z~ - k_2 z~') / cos(theta)
/// u_F = (u_M* u_F* + K_P (K_D theta~' + tan(theta) - tan(theta*) + theta_out)) / u_M
/// theta_out = lambda_2 sigma((K_2 / lambda_2) eta),   eta = x~' + lambda_1 sigma((K_1 / lambda_1) x~)
/// ```
///
/// `u_F` divides by the thrust after clamping, so the flap torque `k_tau u_M u_F` is the one the
/// law asked for whenever the flap is not saturated. Both outputs are clamped into the box.
/// `attitude` is the vehicle at the measured pitch `state.theta`.
#[must_use]
pub fn free_flight_control<T: Real>(
    attitude: &Attitude<'_, T>,
    gains: &FreeFlightGains<T>,
    reference: &FreeFlightReference<T>,
    state: &State<T>,
) -> FreeFlightOutput<T> {
    let params = attitude.params();
    let target = &reference.state;
    let error = State {
        x: state.x - target.x,
        xdot: state.xdot - target.xdot,
        z: state.z - target.z,
        zdot: state.zdot - target.zdot,
        theta: state.theta - target.theta,
        thetadot: state.thetadot - target.thetadot,
    };
    let Pitch { sin, cos } = attitude.pitch();
    let cos = cos.max(T::lit(MIN_COS_PITCH));
    let vertical = reference.input.thrust * reference.pitch_cos
        - gains.height_gain * error.z
        - gains.height_rate_gain * error.zdot;
    let thrust = (vertical / cos).clamp_to(params.thrust_min, params.thrust_max);

    let eta = error.xdot
        + gains.position_level * saturation(gains.position_gain / gains.position_level * error.x);
    let theta_out =
        gains.velocity_level * saturation(gains.velocity_gain / gains.velocity_level * eta);
    let tan_pitch = sin / cos;
    let tan_target = reference.pitch_sin / reference.pitch_cos.max(T::lit(MIN_COS_PITCH));
    let torque = reference.input.thrust * reference.input.flap
        + gains.attitude_gain
            * (gains.attitude_rate_weight * error.thetadot + tan_pitch - tan_target + theta_out);
    let flap = (torque / thrust).clamp_to(-params.flap_max, params.flap_max);
    FreeFlightOutput {
        command: Input { thrust, flap },
        error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturation_has_the_listed_properties() {
        for i in -300..=300 {
            let s = f64::from(i) / 100.0;
            let value = saturation(s);
            if s != 0.0 {
                assert!(s * value > 0.0);
            }
            if s.abs() >= 1.0 {
                assert_eq!(value, s.signum());
            } else if s != 0.0 {
                assert!(s.abs() < value.abs() && value.abs() < 1.0);
            }
            let slope = (saturation(s + 1e-6) - saturation(s - 1e-6)) / 2e-6;
            assert!(slope.abs() <= 2.0);
        }
        assert_eq!(saturation(0.0_f64), 0.0);
    }

    #[test]
    fn recipe_gives_the_documented_defaults() {
        let gains = FreeFlightGains::<f64>::standard();
        assert!((gains.velocity_level - 0.15625).abs() < 1e-15);
        assert!((gains.position_gain - 0.25).abs() < 1e-15);
        assert!((gains.velocity_gain - 1.25).abs() < 1e-15);
        assert!(gains.is_valid());
    }
}
