//! State, input and disturbance types and the contact geometry (SPEC 1, 4).

use crate::{Attitude, Params, Real};

/// Free-flight state `xi = (x, xdot, z, zdot, theta, thetadot)` of the centre of mass and pitch
/// (SPEC 1). Inertial frame: `x` horizontal towards the wall, `z` up. Also used for its time
/// derivative.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct State<T> {
    /// `x`, horizontal position of the centre of mass, m.
    pub x: T,
    /// `xdot`, horizontal speed, m/s.
    pub xdot: T,
    /// `z`, height of the centre of mass, m.
    pub z: T,
    /// `zdot`, vertical speed, m/s.
    pub zdot: T,
    /// `theta`, pitch, rad; positive tilts the thrust towards the wall.
    pub theta: T,
    /// `thetadot`, pitch rate, rad/s.
    pub thetadot: T,
}

/// Every component's name, in declaration order: the order of [`State::to_array`], and the
/// field names of the scenario's per-state tables, the log's state messages and Python's
/// columns.
pub const STATE_NAMES: [&str; 6] = ["x", "xdot", "z", "zdot", "theta", "thetadot"];

impl<T: Copy> State<T> {
    /// The components, in declaration order ([`STATE_NAMES`]).
    #[must_use]
    pub const fn to_array(&self) -> [T; 6] {
        [
            self.x,
            self.xdot,
            self.z,
            self.zdot,
            self.theta,
            self.thetadot,
        ]
    }

    /// The state of `values`, in declaration order ([`STATE_NAMES`]).
    #[must_use]
    pub const fn from_array(values: [T; 6]) -> Self {
        let [x, xdot, z, zdot, theta, thetadot] = values;
        Self {
            x,
            xdot,
            z,
            zdot,
            theta,
            thetadot,
        }
    }

    /// Every component through `f` (a change of precision, a per-component setting).
    #[must_use]
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> State<U> {
        State {
            x: f(self.x),
            xdot: f(self.xdot),
            z: f(self.z),
            zdot: f(self.zdot),
            theta: f(self.theta),
            thetadot: f(self.thetadot),
        }
    }
}

/// Generalised coordinates of the vertical-interaction mode (SPEC 4): the pitch and the height
/// `beta` of the contact point `P_V1`, which touches the wall.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactState<T> {
    /// `theta`, pitch, rad.
    pub theta: T,
    /// `thetadot`, pitch rate, rad/s.
    pub thetadot: T,
    /// `beta`, height of `P_V1`, m.
    pub beta: T,
    /// `betadot`, vertical speed of `P_V1` along the wall, m/s.
    pub betadot: T,
}

/// Actuator inputs `u = (u_M, u_F)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Input<T> {
    /// `u_M`, propeller thrust along the body up axis, N, in `[thrust_min, thrust_max]`.
    pub thrust: T,
    /// `u_F`, flap angle of attack, rad, in `[-flap_max, flap_max]`.
    pub flap: T,
}

/// Exogenous forces on the centre of mass (wind), inertial frame, N (SPEC 3: `d_x`, `d_z`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Disturbance<T> {
    /// `d_x`, horizontal force, N.
    pub x: T,
    /// `d_z`, vertical force, N.
    pub z: T,
}

/// `(sin, cos)` of `theta + gamma_M`, the arm from the centre of mass to `P_V1` (SPEC 1: `s`, `c`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmAngle<T> {
    /// `s = sin(theta + gamma_M)`.
    pub sin: T,
    /// `c = cos(theta + gamma_M)`.
    pub cos: T,
}

/// `(sin, cos)` of the pitch `theta` itself. An [`Attitude`] evaluates it once for every
/// formula at that pitch: the same bits as evaluating it again, at a fraction of the cost of
/// the transcendental calls.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pitch<T> {
    /// `sin(theta)`.
    pub sin: T,
    /// `cos(theta)`.
    pub cos: T,
}

impl<T: Real> Pitch<T> {
    /// Evaluates `sin` and `cos` at a pitch angle.
    #[inline]
    #[must_use]
    pub fn at(theta: T) -> Self {
        let (sin, cos) = theta.sin_cos();
        Self { sin, cos }
    }
}

impl<T: Real> ArmAngle<T> {
    /// Evaluates `s` and `c` at a pitch angle.
    #[inline]
    #[must_use]
    pub fn at(params: &Params<T>, theta: T) -> Self {
        let (sin, cos) = (theta + params.arm_angle).sin_cos();
        Self { sin, cos }
    }
}

impl<T: Real> Input<T> {
    /// Clamps both inputs into the box `U` of the paper (NaN goes to the lower limit).
    #[inline]
    #[must_use]
    pub fn clamped(self, params: &Params<T>) -> Self {
        Self {
            thrust: self.thrust.clamp_to(params.thrust_min, params.thrust_max),
            flap: self.flap.clamp_to(-params.flap_max, params.flap_max),
        }
    }

    /// `true` when both inputs are finite and inside the box `U`.
    #[must_use]
    pub fn is_inside_box(&self, params: &Params<T>) -> bool {
        self.thrust >= params.thrust_min
            && self.thrust <= params.thrust_max
            && self.flap >= -params.flap_max
            && self.flap <= params.flap_max
    }
}

impl<T: Real> State<T> {
    /// The initial state of the paper's docking scenario (section 4.4, SPEC 10):
    /// `(x, xdot, z, zdot, theta, thetadot) = (0.1, 0, 2.8, 0, 0, 0)`, hovering 0.2 m below
    /// the first phase's `z* = 3` m. The one definition: scenarios default to it.
    #[must_use]
    pub fn paper_initial() -> Self {
        Self {
            x: T::lit(0.1),
            xdot: T::ZERO,
            z: T::lit(2.8),
            zdot: T::ZERO,
            theta: T::ZERO,
            thetadot: T::ZERO,
        }
    }

    /// The same state in another precision (e.g. a simulator's f64 state for an f32 controller).
    #[must_use]
    pub fn cast<U: Real>(&self) -> State<U> {
        State {
            x: U::lit(self.x.to_f64()),
            xdot: U::lit(self.xdot.to_f64()),
            z: U::lit(self.z.to_f64()),
            zdot: U::lit(self.zdot.to_f64()),
            theta: U::lit(self.theta.to_f64()),
            thetadot: U::lit(self.thetadot.to_f64()),
        }
    }

    /// `true` when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.x.is_finite()
            && self.xdot.is_finite()
            && self.z.is_finite()
            && self.zdot.is_finite()
            && self.theta.is_finite()
            && self.thetadot.is_finite()
    }

    /// `alpha_V = x + l_V cos(theta + gamma_M)`, horizontal position of `P_V1`, m
    /// ([`Attitude::contact_point_x`]).
    #[inline]
    #[must_use]
    pub fn contact_point_x(&self, params: &Params<T>) -> T {
        Attitude::new(params, self.theta)
            .with_arm(ArmAngle::at(params, self.theta))
            .contact_point_x(self)
    }

    /// `alpha_V_dot = xdot - l_V sin(theta + gamma_M) thetadot`, horizontal speed of `P_V1`, m/s.
    #[inline]
    #[must_use]
    pub fn contact_point_x_rate(&self, params: &Params<T>) -> T {
        self.xdot - params.arm_length * ArmAngle::at(params, self.theta).sin * self.thetadot
    }

    /// `beta = z - l_V sin(theta + gamma_M)`, height of `P_V1`, m.
    #[inline]
    #[must_use]
    pub fn contact_point_z(&self, params: &Params<T>) -> T {
        self.z - params.arm_length * ArmAngle::at(params, self.theta).sin
    }

    /// The VI coordinates of this state (SPEC 4): `beta = z - l_V s`,
    /// `betadot = zdot - l_V c thetadot` ([`Attitude::to_contact`]). `x` and `xdot` are
    /// dropped: on the wall they follow from the constraint.
    #[must_use]
    pub fn to_contact(&self, params: &Params<T>) -> ContactState<T> {
        Attitude::new(params, self.theta)
            .with_arm(ArmAngle::at(params, self.theta))
            .to_contact(self)
    }

    /// Kinetic energy `M (xdot^2 + zdot^2) / 2 + J thetadot^2 / 2`, J.
    #[must_use]
    pub fn kinetic_energy(&self, params: &Params<T>) -> T {
        T::HALF
            * (params.mass * (self.xdot.squared() + self.zdot.squared())
                + params.inertia * self.thetadot.squared())
    }
}

impl<T: Real> ContactState<T> {
    /// The free-flight state of a vehicle whose `P_V1` touches a wall at `wall` (SPEC 4,
    /// [`Attitude::to_free_flight`]).
    #[must_use]
    pub fn to_free_flight(&self, params: &Params<T>, wall: T) -> State<T> {
        Attitude::new(params, self.theta)
            .with_arm(ArmAngle::at(params, self.theta))
            .to_free_flight(self, wall)
    }

    /// `true` when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.theta.is_finite()
            && self.thetadot.is_finite()
            && self.beta.is_finite()
            && self.betadot.is_finite()
    }

    /// `true` while `-gamma_M < theta < gamma_F`, where `G(theta)` is invertible (5).
    #[must_use]
    pub fn geometry_valid(&self, params: &Params<T>) -> bool {
        self.theta > -params.arm_angle && self.theta < params.flap_arm_angle
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_vocabulary_round_trips_in_declaration_order() {
        let state = State {
            x: 1.0,
            xdot: 2.0,
            z: 3.0,
            zdot: 4.0,
            theta: 5.0,
            thetadot: 6.0,
        };
        assert_eq!(state.to_array(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(State::from_array(state.to_array()), state);
        assert_eq!(state.map(|v| v * 10.0).to_array()[5], 60.0);
        assert_eq!(STATE_NAMES, ["x", "xdot", "z", "zdot", "theta", "thetadot"]);
    }
}
