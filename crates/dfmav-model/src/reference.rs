//! Reference inversion (SPEC 6, the paper's Appendix A): from a time law to the state and
//! input references `(xi*, u*)` of each mode.

use crate::{
    ArmAngle, Attitude, ContactState, Input, Params, Real, State, Vec2, Vehicle, design_drift,
};

/// One sample of a time law and its derivatives, `q = (rho, rho', rho'', rho''', rho'''')`.
///
/// Units follow the quantity the law drives: m for a position (FF `x*`, VI slide `beta*`), rad
/// for an angle (VI rotate `theta*`), per second for each derivative.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimeLawSample<T> {
    /// `rho`.
    pub value: T,
    /// `rho'`.
    pub rate: T,
    /// `rho''`.
    pub accel: T,
    /// `rho'''`.
    pub jerk: T,
    /// `rho''''`.
    pub snap: T,
}

impl<T: Real> TimeLawSample<T> {
    /// A constant: `rho = value`, every derivative zero.
    #[must_use]
    pub fn constant(value: T) -> Self {
        Self {
            value,
            rate: T::ZERO,
            accel: T::ZERO,
            jerk: T::ZERO,
            snap: T::ZERO,
        }
    }

    /// `true` when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.value.is_finite()
            && self.rate.is_finite()
            && self.accel.is_finite()
            && self.jerk.is_finite()
            && self.snap.is_finite()
    }
}

/// The free-flight reference `(xi*, u*)` of (A.1)-(A.2), with the pitch acceleration it needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeFlightReference<T> {
    /// `xi* = (x*, x*', z*, z*', theta*, theta*')`.
    pub state: State<T>,
    /// `theta*''`, rad/s^2.
    pub pitch_accel: T,
    /// `u* = (u_M*, u_F*)`.
    pub input: Input<T>,
    /// `sin(theta*)`.
    pub pitch_sin: T,
    /// `cos(theta*)`.
    pub pitch_cos: T,
}

/// Inverts the design model (2) along `x* = x`, `z* = z` (SPEC 6, FF):
///
/// ```text
/// n = M x*'' + lambda_x0 x*',  d = M (z*'' + g)
/// theta* = atan2(n, d),  u_M* = sqrt(n^2 + d^2) (= d / cos theta*),
/// u_F* = -J theta*'' / (k_tau u_M*)
/// ```
///
/// with `theta*'` and `theta*''` from the derivatives of `n` and `d`. `None` when the required
/// thrust vanishes (`n = d = 0`: free fall) or a value is not finite.
///
/// # Example
/// ```
/// use dfmav_model::{free_flight_reference, Params, TimeLawSample};
/// let params = Params::<f64>::paper();
/// let hover = free_flight_reference(
///     &params,
///     &TimeLawSample::constant(0.0),
///     &TimeLawSample::constant(3.0),
/// ).unwrap();
/// assert_eq!(hover.state.theta, 0.0);
/// assert!((hover.input.thrust - params.hover_thrust()).abs() < 1e-12);
/// ```
#[must_use]
pub fn free_flight_reference<T: Real>(
    params: &Params<T>,
    x: &TimeLawSample<T>,
    z: &TimeLawSample<T>,
) -> Option<FreeFlightReference<T>> {
    let m = params.mass;
    let drag = params.ram_drag;
    let n = m * x.accel + drag * x.rate;
    let n1 = m * x.jerk + drag * x.accel;
    let n2 = m * x.snap + drag * x.jerk;
    let d = m * (z.accel + params.gravity);
    let d1 = m * z.jerk;
    let d2 = m * z.snap;
    let r2 = n * n + d * d;
    if !r2.is_finite() || r2 <= T::EPSILON {
        return None;
    }
    let thrust = r2.sqrt();
    let cross = n1 * d - n * d1;
    let pitch_rate = cross / r2;
    let pitch_accel = ((n2 * d - n * d2) * r2 - T::TWO * cross * (n * n1 + d * d1)) / (r2 * r2);
    let flap = -params.inertia * pitch_accel / (params.flap_torque_gain * thrust);
    let reference = FreeFlightReference {
        state: State {
            x: x.value,
            xdot: x.rate,
            z: z.value,
            zdot: z.rate,
            theta: n.atan2(d),
            thetadot: pitch_rate,
        },
        pitch_accel,
        input: Input { thrust, flap },
        pitch_sin: n / thrust,
        pitch_cos: d / thrust,
    };
    (reference.state.is_finite() && flap.is_finite()).then_some(reference)
}

/// The reference shape of a VI phase (SPEC 6, VI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactShape<T> {
    /// Slide along the wall: `beta* = rho`, `theta* = pitch` (constant).
    Slide {
        /// `theta_c`, the constant pitch, rad.
        pitch: T,
    },
    /// Rotate about `P_V1`: `theta* = rho`, `beta* = height` (constant).
    Rotate {
        /// `beta_c`, the constant contact height, m.
        height: T,
    },
}

/// The VI reference `(xi*, u*)` of (A.3)-(A.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactReference<T> {
    /// `(theta*, theta*', beta*, beta*')`.
    pub state: ContactState<T>,
    /// `(theta*'', beta*'')`.
    pub accel: Vec2<T>,
    /// `(F_1*, F_2*)` of (A.4).
    pub virtual_input: Vec2<T>,
    /// `u* = (u_M*, u_F*)`.
    pub input: Input<T>,
    /// `(sin, cos)` of `theta* + gamma_M` (to map the reference to free-flight coordinates
    /// without evaluating them again, through [`attitude`](Self::attitude)).
    pub arm: ArmAngle<T>,
}

impl<T: Real> ContactReference<T> {
    /// The vehicle of `params` at the reference's pitch `theta*`, its arm angle already known.
    #[must_use]
    pub fn attitude<'a>(&self, params: &'a Params<T>) -> Attitude<'a, T> {
        Attitude::new(params, self.state.theta).with_arm(self.arm)
    }
}

/// Inverts the design model (9)-(10) with the nominal wall friction `lambda_V0` (SPEC 6, VI):
/// `F_1* = theta*'' + l_theta`, `F_2* = beta*'' + l_beta`,
/// `(u_M*, u_M* u_F*) = G^-1(theta*) L(theta*) (F_1*, F_2*)`.
///
/// `None` outside the contact geometry, for a singular `G`, a non-positive thrust or non-finite
/// values.
#[must_use]
pub fn contact_reference<T: Real>(
    vehicle: &Vehicle<'_, T>,
    shape: ContactShape<T>,
    law: &TimeLawSample<T>,
) -> Option<ContactReference<T>> {
    let params = vehicle.params();
    let (state, accel) = match shape {
        ContactShape::Slide { pitch } => (
            ContactState {
                theta: pitch,
                thetadot: T::ZERO,
                beta: law.value,
                betadot: law.rate,
            },
            Vec2::new(T::ZERO, law.accel),
        ),
        ContactShape::Rotate { height } => (
            ContactState {
                theta: law.value,
                thetadot: law.rate,
                beta: height,
                betadot: T::ZERO,
            },
            Vec2::new(law.accel, T::ZERO),
        ),
    };
    if !state.geometry_valid(params) {
        return None;
    }
    let attitude = vehicle.at(state.theta);
    let arm = attitude.arm();
    let drift = design_drift(
        params,
        arm,
        state.thetadot,
        state.betadot,
        params.wall_friction,
    )?;
    let virtual_input = Vec2::new(accel.x + drift.x, accel.y + drift.y);
    let input = attitude.inputs_from_virtual(virtual_input)?;
    let reference = ContactReference {
        state,
        accel,
        virtual_input,
        input,
        arm,
    };
    (reference.state.is_finite() && input.flap.is_finite()).then_some(reference)
}
