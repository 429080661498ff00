//! The FF closed loop (plant (1) + law (17)-(18)) linearised about hover at (0, 3). Shared by
//! `tests/closed_loop.rs` and `examples/linearised_modes.rs`.

#![allow(dead_code, unreachable_pub)]

use dfmav_control::{FreeFlightGains, free_flight_control};
use dfmav_model::{
    Attitude, Disturbance, Params, State, TimeLawSample, free_flight_plant, free_flight_reference,
};
use nalgebra::SMatrix;

/// Eigenvalues of the closed loop (plant (1) + FF law) linearised about hover at (0, 3).
pub fn hover_eigenvalues(gains: &FreeFlightGains<f64>) -> Vec<(f64, f64)> {
    let params = Params::<f64>::paper();
    let reference = free_flight_reference(
        &params,
        &TimeLawSample::constant(0.0),
        &TimeLawSample::constant(3.0),
    )
    .expect("hover has a reference");
    let closed = |s: &[f64; 6]| {
        let state = State {
            x: s[0],
            xdot: s[1],
            z: s[2],
            zdot: s[3],
            theta: s[4],
            thetadot: s[5],
        };
        let attitude = Attitude::new(&params, state.theta);
        let command = free_flight_control(&attitude, gains, &reference, &state).command;
        let d = free_flight_plant(&params, &state, command, Disturbance::default());
        [d.x, d.xdot, d.z, d.zdot, d.theta, d.thetadot]
    };
    let origin = [0.0, 0.0, 3.0, 0.0, 0.0, 0.0];
    let h = 1e-6;
    let mut jacobian = SMatrix::<f64, 6, 6>::zeros();
    for j in 0..6 {
        let mut plus = origin;
        let mut minus = origin;
        plus[j] += h;
        minus[j] -= h;
        let (fp, fm) = (closed(&plus), closed(&minus));
        for i in 0..6 {
            jacobian[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jacobian
        .complex_eigenvalues()
        .iter()
        .map(|c| (c.re, c.im))
        .collect()
}
