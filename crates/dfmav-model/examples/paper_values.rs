//! Prints the model's derived values for the paper's parameters and classifies the paper's two
//! impacts: `cargo run --release -p dfmav-model --example paper_values`.

use dfmav_model::{Params, restitution};

fn main() {
    let params = Params::<f64>::paper();
    println!(
        "k_tau (flap torque gain)      = {:.5} m/rad",
        params.flap_torque_gain
    );
    println!(
        "dT_i (impact window, 5 %)     = {:.4} s",
        params.impact_window
    );
    for (force, speed) in [(1.0, 1.0), (0.57, 0.22)] {
        let outcome = restitution(&params, force, speed);
        println!(
            "impact F_X = {force:.2} N, alpha_V_dot = {speed:.2} m/s -> {:?} (c_R = {}, min nu = {:.3e} m)",
            outcome.kind, outcome.coefficient, outcome.min_deformation
        );
    }
}
