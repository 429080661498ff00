//! Eigenvalues of the FF closed loop (plant (1) + law (17)-(18)) linearised about hover, for the
//! gain sets SPEC 8 discusses:
//! `cargo run --release -p dfmav-control --example linearised_modes`.

use dfmav_control::{FreeFlightGains, free_flight_control};
use dfmav_model::{
    Disturbance, Params, State, TimeLawSample, free_flight_plant, free_flight_reference,
};
use nalgebra::SMatrix;

fn main() {
    let params = Params::<f64>::paper();
    let sets = [
        ("paper (eps 0.5, K_P 3.5)", FreeFlightGains::paper()),
        (
            "eps 0.1, K_P 10",
            FreeFlightGains::from_recipe(0.1, 10.0, 0.2, 5.0, 1.0, 10.0),
        ),
        ("default (eps 0.05, K_P 10)", FreeFlightGains::standard()),
    ];
    let reference = free_flight_reference(
        &params,
        &TimeLawSample::constant(0.0),
        &TimeLawSample::constant(3.0),
    )
    .expect("hover reference");
    for (name, gains) in sets {
        let closed = |s: &[f64; 6]| {
            let state = State {
                x: s[0],
                xdot: s[1],
                z: s[2],
                zdot: s[3],
                theta: s[4],
                thetadot: s[5],
            };
            let command = free_flight_control(&params, &gains, &reference, &state).command;
            let d = free_flight_plant(&params, &state, command, Disturbance::default());
            [d.x, d.xdot, d.z, d.zdot, d.theta, d.thetadot]
        };
        let origin = [0.0, 0.0, 3.0, 0.0, 0.0, 0.0];
        let h = 1e-6;
        let mut jacobian = SMatrix::<f64, 6, 6>::zeros();
        for j in 0..6 {
            let (mut plus, mut minus) = (origin, origin);
            plus[j] += h;
            minus[j] -= h;
            let (fp, fm) = (closed(&plus), closed(&minus));
            for i in 0..6 {
                jacobian[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        println!("{name}:");
        for c in jacobian.complex_eigenvalues().iter() {
            let zeta = if c.im.abs() > 1e-9 {
                -c.re / c.re.hypot(c.im)
            } else {
                f64::NAN
            };
            println!("  {:+9.3} {:+9.3}j   damping {:.3}", c.re, c.im, zeta);
        }
    }
}
