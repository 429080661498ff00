//! The robustness study of `docs/robustness.md`: a plan flown against walls across (and beyond)
//! the controller's wall interval, at several tick periods and plant drag/friction values.
//!
//! `cargo run --release --example robustness_study -- [scenario] [tick_ms] [from] [to] [drag]
//! [friction]`: drag and friction scale the plant's `lambda_x` and `mu_c`. Each line gives the
//! wall, the outcome, the docking time, the designed approach's predicted ratio and contact-point
//! speed at that wall (meaningful for the `robust` plan), and every impact (time, elastic or
//! inelastic, `F_X`, `alpha_V_dot`, ratio).

use dfmav_scenario::Scenario;

fn main() {
    let mut args = std::env::args().skip(1);
    let file = args
        .next()
        .unwrap_or_else(|| "scenarios/paper_dock_undock.toml".to_owned());
    let tick_ms: i64 = args.next().map_or(1, |a| a.parse().expect("tick in ms"));
    let from: f64 = args.next().map_or(4.90, |a| a.parse().expect("wall from"));
    let to: f64 = args.next().map_or(5.10, |a| a.parse().expect("wall to"));
    let drag: f64 = args.next().map_or(1.0, |a| a.parse().expect("drag scale"));
    let friction: f64 = args
        .next()
        .map_or(1.0, |a| a.parse().expect("friction scale"));
    let scenario = dfmav_scenario::load(file.as_ref()).expect("scenario");
    let design = dfmav_control::design_approach(
        &scenario.config.nominal,
        &scenario.config.intervals,
        &dfmav_control::ApproachSpec::standard(),
    )
    .expect("design");
    println!(
        "design: threshold {:.4} N s/m, gain {:.4} 1/s, origin {:.4} m",
        design.threshold, design.gain, design.origin
    );
    let steps = ((to - from) * 100.0).round() as i64;
    let mut ok = 0;
    for k in 0..=steps {
        let wall = from + k as f64 * 0.01;
        let mut s: Scenario = scenario.clone();
        s.config.truth.wall_position = wall;
        s.config.tick_nanos = tick_ms * 1_000_000;
        s.config.truth.ram_drag *= drag;
        s.config.truth.coulomb_friction *= friction;
        let report = dfmav_scenario::run(&s, None).expect("run");
        let summary = &report.summary;
        let good = summary.succeeded() && summary.releases.len() == 1;
        ok += usize::from(good);
        let impacts: Vec<String> = summary
            .impacts
            .iter()
            .map(|i| {
                format!(
                    "{:.4}s {} {:.3}N {:.3}m/s r={:.3}",
                    i.t,
                    &i.kind[..2],
                    i.f_x,
                    i.contact_speed,
                    i.f_x / i.contact_speed
                )
            })
            .collect();
        let faults: Vec<&str> = summary.faults.iter().map(|f| f.kind).collect();
        let predicted =
            dfmav_control::approach::predict(&s.config.nominal, design.gain, design.origin, wall);
        let docked_at = summary
            .impacts
            .iter()
            .find(|i| i.kind == "inelastic")
            .map_or(f64::NAN, |i| i.t);
        println!(
            "{wall:.2} {:<16} rel={} faults={faults:?} dock={docked_at:.3}s pred r={:.3} v={:.3} | {}",
            summary.termination,
            summary.releases.len(),
            predicted.ratio,
            predicted.contact_speed,
            impacts.join(" | ")
        );
    }
    println!("succeeded: {ok} of {}", steps + 1);
}
