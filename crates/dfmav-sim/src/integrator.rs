//! Classical fourth-order Runge-Kutta for the two flows of the hybrid plant.

use dfmav_model::{
    ContactFault, ContactFlow, ContactPlant, ContactState, Disturbance, Fidelity, Input, Params,
    State, free_flight_plant,
};

/// The classical RK4 tableau's weights, `b = (1, 2, 2, 1) / 6`.
const SIXTH: f64 = 1.0 / 6.0;

fn add_free(a: &State<f64>, k: &State<f64>, h: f64) -> State<f64> {
    State {
        x: a.x + h * k.x,
        xdot: a.xdot + h * k.xdot,
        z: a.z + h * k.z,
        zdot: a.zdot + h * k.zdot,
        theta: a.theta + h * k.theta,
        thetadot: a.thetadot + h * k.thetadot,
    }
}

fn combine_free(
    y: &State<f64>,
    k1: &State<f64>,
    k2: &State<f64>,
    k3: &State<f64>,
    k4: &State<f64>,
    h: f64,
) -> State<f64> {
    let w = h * SIXTH;
    let c = |a: f64, b1: f64, b2: f64, b3: f64, b4: f64| a + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
    State {
        x: c(y.x, k1.x, k2.x, k3.x, k4.x),
        xdot: c(y.xdot, k1.xdot, k2.xdot, k3.xdot, k4.xdot),
        z: c(y.z, k1.z, k2.z, k3.z, k4.z),
        zdot: c(y.zdot, k1.zdot, k2.zdot, k3.zdot, k4.zdot),
        theta: c(y.theta, k1.theta, k2.theta, k3.theta, k4.theta),
        thetadot: c(
            y.thetadot,
            k1.thetadot,
            k2.thetadot,
            k3.thetadot,
            k4.thetadot,
        ),
    }
}

/// One RK4 step of length `h` of the free-flight plant (1), input and disturbance held.
#[must_use]
pub fn rk4_free(
    params: &Params<f64>,
    state: &State<f64>,
    input: Input<f64>,
    disturbance: Disturbance<f64>,
    h: f64,
) -> State<f64> {
    let first = free_flight_plant(params, state, input, disturbance);
    rk4_free_from(params, state, &first, input, disturbance, h)
}

/// [`rk4_free`] from the rate already evaluated at `state` (the first stage), so that a step,
/// its located sub-steps and the tick's own use of the state's pitch share it.
#[must_use]
pub fn rk4_free_from(
    params: &Params<f64>,
    state: &State<f64>,
    first: &State<f64>,
    input: Input<f64>,
    disturbance: Disturbance<f64>,
    h: f64,
) -> State<f64> {
    let f = |s: &State<f64>| free_flight_plant(params, s, input, disturbance);
    let k1 = *first;
    let k2 = f(&add_free(state, &k1, 0.5 * h));
    let k3 = f(&add_free(state, &k2, 0.5 * h));
    let k4 = f(&add_free(state, &k3, h));
    combine_free(state, &k1, &k2, &k3, &k4, h)
}

fn add_contact(a: &ContactState<f64>, k: &ContactState<f64>, h: f64) -> ContactState<f64> {
    ContactState {
        theta: a.theta + h * k.theta,
        thetadot: a.thetadot + h * k.thetadot,
        beta: a.beta + h * k.beta,
        betadot: a.betadot + h * k.betadot,
    }
}

/// One RK4 step of length `h` of the VI plant. Also returns the flow at the start of the step.
///
/// # Errors
/// The first stage that leaves the contact geometry, meets Painleve's paradox or produces a
/// non-finite value.
pub fn rk4_contact(
    params: &Params<f64>,
    fidelity: Fidelity,
    state: &ContactState<f64>,
    input: Input<f64>,
    disturbance: Disturbance<f64>,
    h: f64,
) -> Result<(ContactState<f64>, ContactFlow<f64>), ContactFault> {
    let plant = ContactPlant::new(params, fidelity);
    let first = plant.flow(state, input, disturbance)?;
    let end = rk4_contact_from(&plant, state, &first, input, disturbance, h)?;
    Ok((end, first))
}

/// [`rk4_contact`] from a flow already evaluated at `state` (the first stage), so that a
/// step and its located sub-steps share it.
///
/// # Errors
/// As [`rk4_contact`].
pub fn rk4_contact_from(
    plant: &ContactPlant<'_, f64>,
    state: &ContactState<f64>,
    first: &ContactFlow<f64>,
    input: Input<f64>,
    disturbance: Disturbance<f64>,
    h: f64,
) -> Result<ContactState<f64>, ContactFault> {
    let f = |s: &ContactState<f64>| plant.flow(s, input, disturbance);
    let k1 = first.rate;
    let k2 = f(&add_contact(state, &k1, 0.5 * h))?.rate;
    let k3 = f(&add_contact(state, &k2, 0.5 * h))?.rate;
    let k4 = f(&add_contact(state, &k3, h))?.rate;
    let w = h * SIXTH;
    let c = |a: f64, b1: f64, b2: f64, b3: f64, b4: f64| a + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
    let end = ContactState {
        theta: c(state.theta, k1.theta, k2.theta, k3.theta, k4.theta),
        thetadot: c(
            state.thetadot,
            k1.thetadot,
            k2.thetadot,
            k3.thetadot,
            k4.thetadot,
        ),
        beta: c(state.beta, k1.beta, k2.beta, k3.beta, k4.beta),
        betadot: c(
            state.betadot,
            k1.betadot,
            k2.betadot,
            k3.betadot,
            k4.betadot,
        ),
    };
    Ok(end)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_is_fourth_order_on_the_free_flight_plant() {
        // Halving the step cuts the one-second error by about 2^4.
        let params = Params::<f64>::paper();
        let start = State {
            xdot: 1.0,
            thetadot: 0.3,
            ..State::default()
        };
        let input = Input {
            thrust: 16.0,
            flap: 0.01,
        };
        let run = |n: u32| {
            let h = 1.0 / f64::from(n);
            (0..n).fold(start, |s, _| {
                rk4_free(&params, &s, input, Disturbance::default(), h)
            })
        };
        let reference = run(4096);
        let coarse = run(32);
        let fine = run(64);
        let err = |s: State<f64>| (s.x - reference.x).abs() + (s.theta - reference.theta).abs();
        let ratio = err(coarse) / err(fine);
        assert!((12.0..20.0).contains(&ratio), "ratio {ratio}");
    }
}
