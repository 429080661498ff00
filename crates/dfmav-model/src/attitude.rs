//! One evaluation context per pitch: every formula of the model that depends on `theta` is a
//! method of [`Attitude`], written once, and the transcendental calls it needs are made at most
//! once per context.

use core::cell::Cell;

use crate::{
    ActuatorArms, ArmAngle, ContactState, Disturbance, Input, Mat2, Params, Pitch, Real, State,
    Vec2, inertia_matrix,
};

/// A parameter set with the geometry's constants ([`ActuatorArms`], the first row of `G`)
/// evaluated once: what stays the same from one evaluation to the next. A controller or a plant
/// keeps one and evaluates each pitch with [`at`](Self::at).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vehicle<'a, T> {
    params: &'a Params<T>,
    arms: ActuatorArms<T>,
}

impl<'a, T: Real> Vehicle<'a, T> {
    /// The vehicle of `params`.
    #[must_use]
    pub fn new(params: &'a Params<T>) -> Self {
        Self::with_arms(params, ActuatorArms::new(params))
    }

    /// The vehicle of `params` with the geometry's constants a caller keeps (they must be
    /// `ActuatorArms::new(params)`).
    #[must_use]
    pub fn with_arms(params: &'a Params<T>, arms: ActuatorArms<T>) -> Self {
        Self { params, arms }
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &'a Params<T> {
        self.params
    }

    /// The geometry's constants.
    #[must_use]
    pub fn arms(&self) -> ActuatorArms<T> {
        self.arms
    }

    /// The vehicle at pitch `theta`.
    #[must_use]
    pub fn at(&self, theta: T) -> Attitude<'a, T> {
        let attitude = Attitude::new(self.params, theta);
        attitude.arms.set(Some(self.arms));
        attitude
    }
}

/// The vehicle at one pitch `theta` (SPEC 1, 3, 4): its parameters and, each evaluated when a
/// formula first asks for it and then kept, `(sin, cos)` of `theta` ([`Pitch`]), of
/// `theta + gamma_M` ([`ArmAngle`]) and the geometry's constants ([`ActuatorArms`]).
///
/// The state-, input- and matrix-valued formulas that depend on the pitch are its methods; the
/// free functions and the state methods of the same names (for example
/// [`lateral_force`](crate::lateral_force) or [`State::to_contact`]) evaluate one context and
/// call them. A caller that evaluates several formulas at one pitch (a control tick, an
/// integrator stage) builds one context and so makes each transcendental call once.
///
/// The states handed to its methods must be at this pitch (`state.theta == theta`); the
/// context does not check it.
///
/// Where a context crosses a function boundary, the compiler cannot see which parts are
/// already evaluated and keeps the evaluation paths (and their register spills) at every use.
/// A caller that knows what its formulas need seeds it ([`with_pitch`](Self::with_pitch),
/// [`with_arm`](Self::with_arm)); the flight computer seeds the measured pitch, which its laws
/// and `F_X` always use (BENCHMARKS.md, "Instructions per tick").
///
/// # Example
/// ```
/// use dfmav_model::{Attitude, Input, Params, State, lateral_force};
/// let params = Params::<f64>::paper();
/// let state = State { x: 4.0, theta: 0.1, ..State::default() };
/// let input = Input { thrust: 6.0, flap: 0.05 };
/// let attitude = Attitude::new(&params, state.theta);
/// assert_eq!(attitude.lateral_force(input), lateral_force(&params, state.theta, input));
/// assert_eq!(attitude.to_contact(&state), state.to_contact(&params));
/// ```
#[derive(Clone, Debug)]
pub struct Attitude<'a, T: Copy> {
    params: &'a Params<T>,
    theta: T,
    pitch: Cell<Option<Pitch<T>>>,
    arm: Cell<Option<ArmAngle<T>>>,
    arms: Cell<Option<ActuatorArms<T>>>,
}

impl<'a, T: Real> Attitude<'a, T> {
    /// The vehicle of `params` at pitch `theta`. Nothing is evaluated yet.
    #[must_use]
    pub fn new(params: &'a Params<T>, theta: T) -> Self {
        Self {
            params,
            theta,
            pitch: Cell::new(None),
            arm: Cell::new(None),
            arms: Cell::new(None),
        }
    }

    /// This context with `(sin, cos)` of its pitch already known (a caller's cache; it must
    /// be `Pitch::at(theta)`).
    #[must_use]
    pub fn with_pitch(self, pitch: Pitch<T>) -> Self {
        self.pitch.set(Some(pitch));
        self
    }

    /// This context with `(s, c)` of its arm angle already known (a caller's cache; it must be
    /// `ArmAngle::at(params, theta)`).
    #[must_use]
    pub fn with_arm(self, arm: ArmAngle<T>) -> Self {
        self.arm.set(Some(arm));
        self
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &'a Params<T> {
        self.params
    }

    /// The pitch, rad.
    #[must_use]
    pub fn theta(&self) -> T {
        self.theta
    }

    /// `(sin, cos)` of `theta`.
    #[inline(always)]
    #[must_use]
    pub fn pitch(&self) -> Pitch<T> {
        if let Some(pitch) = self.pitch.get() {
            return pitch;
        }
        let pitch = Pitch::at(self.theta);
        self.pitch.set(Some(pitch));
        pitch
    }

    /// `(s, c)`: `(sin, cos)` of `theta + gamma_M`.
    #[inline(always)]
    #[must_use]
    pub fn arm(&self) -> ArmAngle<T> {
        if let Some(arm) = self.arm.get() {
            return arm;
        }
        let arm = ArmAngle::at(self.params, self.theta);
        self.arm.set(Some(arm));
        arm
    }

    /// The geometry's constants.
    #[inline(always)]
    #[must_use]
    pub fn arms(&self) -> ActuatorArms<T> {
        if let Some(arms) = self.arms.get() {
            return arms;
        }
        let arms = ActuatorArms::new(self.params);
        self.arms.set(Some(arms));
        arms
    }

    /// `alpha_V = x + l_V cos(theta + gamma_M)`, horizontal position of `P_V1`, m.
    #[inline]
    #[must_use]
    pub fn contact_point_x(&self, state: &State<T>) -> T {
        state.x + self.params.arm_length * self.arm().cos
    }

    /// The impact guard in FF: `alpha_V - alpha_bar` (SPEC 5.1), m.
    #[inline]
    #[must_use]
    pub fn impact_guard(&self, state: &State<T>) -> T {
        self.contact_point_x(state) - self.params.wall_position
    }

    /// The VI coordinates of `state` (SPEC 4): `beta = z - l_V s`,
    /// `betadot = zdot - l_V c thetadot`.
    #[inline]
    #[must_use]
    pub fn to_contact(&self, state: &State<T>) -> ContactState<T> {
        let arm = self.arm();
        ContactState {
            theta: state.theta,
            thetadot: state.thetadot,
            beta: state.z - self.params.arm_length * arm.sin,
            betadot: state.zdot - self.params.arm_length * arm.cos * state.thetadot,
        }
    }

    /// The free-flight state of a vehicle whose `P_V1` touches a wall at `wall` (SPEC 4):
    /// `x = wall - l_V c`, `xdot = l_V s thetadot`, `z = beta + l_V s`,
    /// `zdot = betadot + l_V c thetadot`.
    #[inline]
    #[must_use]
    pub fn to_free_flight(&self, contact: &ContactState<T>, wall: T) -> State<T> {
        let arm = self.arm();
        let l = self.params.arm_length;
        State {
            x: wall - l * arm.cos,
            xdot: l * arm.sin * contact.thetadot,
            z: contact.beta + l * arm.sin,
            zdot: contact.betadot + l * arm.cos * contact.thetadot,
            theta: contact.theta,
            thetadot: contact.thetadot,
        }
    }

    /// `F_X = u_M sin(theta) + k_F u_M u_F cos(theta)`, the horizontal resultant of thrust and
    /// flap lift (11), N. Positive pushes towards the wall.
    #[inline]
    #[must_use]
    pub fn lateral_force(&self, input: Input<T>) -> T {
        let pitch = self.pitch();
        input.thrust * (pitch.sin + self.params.flap_lift_gain * input.flap * pitch.cos)
    }

    /// Time derivative of `state` under the full plant (1) (SPEC 3): thrust, flap lift and flap
    /// torque, the true ram drag `lambda_x` and the disturbance forces.
    #[inline]
    #[must_use]
    pub fn free_flight_plant(
        &self,
        state: &State<T>,
        input: Input<T>,
        disturbance: Disturbance<T>,
    ) -> State<T> {
        let params = self.params;
        let Pitch { sin, cos } = self.pitch();
        let lift = params.flap_lift_gain * input.thrust * input.flap;
        let inverse_mass = T::ONE / params.mass;
        State {
            x: state.xdot,
            xdot: (input.thrust * sin + lift * cos - params.ram_drag * state.xdot + disturbance.x)
                * inverse_mass,
            z: state.zdot,
            zdot: (input.thrust * cos - lift * sin + disturbance.z) * inverse_mass - params.gravity,
            theta: state.thetadot,
            thetadot: -params.flap_torque_gain * input.thrust * input.flap / params.inertia,
        }
    }

    /// The generalised actuator-force matrix `G(theta)` of (4).
    #[inline]
    #[must_use]
    pub fn actuator_matrix(&self) -> Mat2<T> {
        self.arms().matrix(self.params, self.pitch())
    }

    /// `(u_M, u_M u_F) = G^-1(theta) L(theta) (F_1, F_2)` (10): thrust and thrust-times-flap
    /// that produce the virtual inputs `(F_1, F_2)`. `None` if `G` is singular.
    #[inline]
    #[must_use]
    pub fn thrust_and_lift_from_virtual(&self, virtual_input: Vec2<T>) -> Option<Vec2<T>> {
        let forces = inertia_matrix(self.params, self.arm(), T::ZERO) * virtual_input;
        self.actuator_matrix().try_solve(forces)
    }

    /// The actuator inputs that produce the virtual inputs `(F_1, F_2)` (10). `None` if `G` is
    /// singular or the thrust would not be positive (then `u_F` is undefined).
    #[inline]
    #[must_use]
    pub fn inputs_from_virtual(&self, virtual_input: Vec2<T>) -> Option<Input<T>> {
        let thrust_and_lift = self.thrust_and_lift_from_virtual(virtual_input)?;
        if thrust_and_lift.x <= T::EPSILON || !thrust_and_lift.y.is_finite() {
            return None;
        }
        Some(Input {
            thrust: thrust_and_lift.x,
            flap: thrust_and_lift.y / thrust_and_lift.x,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Params<f64> {
        Params::paper()
    }

    #[test]
    fn each_formula_is_its_definition_at_the_contexts_pitch() {
        let params = params();
        for k in -4..=4 {
            let theta = 0.1 * f64::from(k);
            // Through `Real`, as the model evaluates them (libm, not the platform's).
            let (sin, cos) = Real::sin_cos(theta);
            let (s, c) = Real::sin_cos(theta + params.arm_angle);
            let state = State {
                x: 4.2,
                xdot: 0.3,
                z: 2.9,
                zdot: -0.1,
                theta,
                thetadot: 0.7,
            };
            let input = Input {
                thrust: 6.5,
                flap: -0.04,
            };
            let attitude = Attitude::new(&params, theta);
            let l = params.arm_length;
            assert_eq!(attitude.contact_point_x(&state), state.x + l * c);
            assert_eq!(
                attitude.impact_guard(&state),
                state.x + l * c - params.wall_position
            );
            let lateral = input.thrust * (sin + params.flap_lift_gain * input.flap * cos);
            assert_eq!(attitude.lateral_force(input), lateral);
            let contact = attitude.to_contact(&state);
            assert_eq!(contact.beta, state.z - l * s);
            assert_eq!(contact.betadot, state.zdot - l * c * state.thetadot);
            let back = attitude.to_free_flight(&contact, state.x + l * c);
            assert!((back.x - state.x).abs() < 1e-12 && (back.z - state.z).abs() < 1e-12);
            let matrix = attitude.actuator_matrix();
            let arms = ActuatorArms::new(&params);
            assert_eq!(
                matrix,
                Mat2::new(arms.thrust, arms.flap, cos, -params.flap_lift_gain * sin)
            );
        }
    }

    #[test]
    fn a_context_uses_what_it_was_seeded_with_and_evaluates_the_rest() {
        let params = params();
        let input = Input {
            thrust: 2.0,
            flap: 0.5,
        };
        // A seed is taken as given: `(sin, cos) = (0, 1)` at a pitch of 0.3 gives the level
        // vehicle's F_X, and the arm angle is still that of 0.3.
        let seeded = Attitude::new(&params, 0.3).with_pitch(Pitch { sin: 0.0, cos: 1.0 });
        assert_eq!(
            seeded.lateral_force(input),
            input.thrust * params.flap_lift_gain * input.flap
        );
        assert_eq!(seeded.arm(), ArmAngle::at(&params, 0.3));
        // The vehicle's contexts carry its constants.
        let vehicle = Vehicle::new(&params);
        assert_eq!(vehicle.at(0.3).arms(), ActuatorArms::new(&params));
        assert_eq!(vehicle.at(0.3).theta(), 0.3);
    }

    #[test]
    fn a_context_works_in_single_precision() {
        let params = Params::<f32>::paper();
        let attitude = Vehicle::new(&params).at(0.05);
        let input = attitude
            .inputs_from_virtual(Vec2::new(0.0, params.gravity))
            .expect("the hover input exists inside the geometry");
        assert!(input.thrust > 0.0 && input.thrust.is_finite());
    }
}
