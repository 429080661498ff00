//! Eigenvalues of the FF closed loop (plant (1) + law (17)-(18)) linearised about hover, for the
//! gain sets SPEC 8 discusses:
//! `cargo run --release -p dfmav-control --example linearised_modes`.

use dfmav_control::FreeFlightGains;

#[path = "../tests/common/linearise.rs"]
mod linearise;

fn main() {
    let sets = [
        ("paper (eps 0.5, K_P 3.5)", FreeFlightGains::paper()),
        (
            "eps 0.1, K_P 10",
            dfmav_control::FreeFlightRecipe {
                eps: 0.1,
                ..dfmav_control::FreeFlightRecipe::standard()
            }
            .gains(),
        ),
        ("default (eps 0.05, K_P 10)", FreeFlightGains::standard()),
    ];
    for (name, gains) in sets {
        println!("{name}:");
        for (re, im) in linearise::hover_eigenvalues(&gains) {
            let zeta = if im.abs() > 1e-9 {
                -re / re.hypot(im)
            } else {
                f64::NAN
            };
            println!("  {re:+9.3} {im:+9.3}j   damping {zeta:.3}");
        }
    }
}
