//! Free-flight dynamics (mode FF): the full plant (1) and the control-design model (2).

use crate::{Attitude, Disturbance, Input, Params, Pitch, Real, State};

/// `F_X = u_M sin(theta) + k_F u_M u_F cos(theta)`, the horizontal resultant of thrust and flap
/// lift (11), N. Positive pushes towards the wall ([`Attitude::lateral_force`]).
#[inline]
#[must_use]
pub fn lateral_force<T: Real>(params: &Params<T>, theta: T, input: Input<T>) -> T {
    Attitude::new(params, theta)
        .with_pitch(Pitch::at(theta))
        .lateral_force(input)
}

/// Time derivative of the free-flight state under the full plant (1) (SPEC 3): thrust, flap
/// lift and flap torque, the true ram drag `lambda_x` and the disturbance forces
/// ([`Attitude::free_flight_plant`]).
///
/// # Example
/// ```
/// use dfmav_model::{free_flight_plant, Disturbance, Input, Params, State};
/// let params = Params::<f64>::paper();
/// let hover = Input { thrust: params.hover_thrust(), flap: 0.0 };
/// let rate = free_flight_plant(&params, &State::default(), hover, Disturbance::default());
/// assert!(rate.zdot.abs() < 1e-12 && rate.xdot == 0.0 && rate.thetadot == 0.0);
/// ```
#[must_use]
pub fn free_flight_plant<T: Real>(
    params: &Params<T>,
    state: &State<T>,
    input: Input<T>,
    disturbance: Disturbance<T>,
) -> State<T> {
    Attitude::new(params, state.theta)
        .with_pitch(Pitch::at(state.theta))
        .free_flight_plant(state, input, disturbance)
}

/// Time derivative of the free-flight state under the control-design model (2): no flap body
/// forces, the nominal ram drag `lambda_x0`, no disturbance.
#[must_use]
pub fn free_flight_design<T: Real>(
    params: &Params<T>,
    state: &State<T>,
    input: Input<T>,
) -> State<T> {
    let (sin, cos) = state.theta.sin_cos();
    let inverse_mass = T::ONE / params.mass;
    State {
        x: state.xdot,
        xdot: (input.thrust * sin - params.ram_drag * state.xdot) * inverse_mass,
        z: state.zdot,
        zdot: input.thrust * cos * inverse_mass - params.gravity,
        theta: state.thetadot,
        thetadot: -params.flap_torque_gain * input.thrust * input.flap / params.inertia,
    }
}
