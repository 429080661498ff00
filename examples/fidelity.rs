//! Runs the paper scenario in both VI fidelities and prints what differs (docs/fidelity.md):
//! `cargo run --release --example fidelity`.

#[path = "../benches/common/mod.rs"]
mod common;

use common::PAPER_SCENARIO;
use dfmav_model::Fidelity;
use dfmav_sim::{Both, Recorder, SimEvent, TickSample};
use dfmav_sim::{Simulation, SummaryBuilder};

/// Contact forces per phase name.
#[derive(Default)]
struct Forces {
    names: Vec<String>,
    rows: Vec<(String, f64, f64, f64, f64, usize)>, // phase, mean F_X, mean N, min N, max N, n
}

impl Recorder for Forces {
    fn tick(&mut self, s: &TickSample<'_>) -> Result<(), dfmav_sim::SimError> {
        let Some(normal) = s.normal_force else {
            return Ok(());
        };
        let name = self
            .names
            .get(usize::from(s.telemetry.phase))
            .cloned()
            .unwrap_or_default();
        if self.rows.last().is_none_or(|r| r.0 != name) {
            self.rows
                .push((name, 0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY, 0));
        }
        if let Some(row) = self.rows.last_mut() {
            row.1 += s.lateral_force;
            row.2 += normal;
            row.3 = row.3.min(normal);
            row.4 = row.4.max(normal);
            row.5 += 1;
        }
        Ok(())
    }
    fn event(&mut self, _: &SimEvent) -> Result<(), dfmav_sim::SimError> {
        Ok(())
    }
}

fn main() {
    for fidelity in [Fidelity::Paper, Fidelity::Rigid] {
        let mut scenario = dfmav_scenario::parse(PAPER_SCENARIO, "paper_dock_undock.toml".as_ref())
            .expect("the paper scenario parses");
        scenario.config.fidelity = fidelity;
        let mut simulation = Simulation::new(scenario.config.clone()).expect("configures");
        let mut summary = SummaryBuilder::new(scenario.phase_names.clone());
        let mut forces = Forces {
            names: scenario.phase_names.clone(),
            ..Forces::default()
        };
        let outcome = simulation
            .run(&mut Both(&mut summary, &mut forces))
            .expect("runs");
        let summary = summary.finish(&outcome);
        println!("fidelity {fidelity:?}: termination {}", summary.termination);
        for impact in &summary.impacts {
            println!(
                "  impact  t = {:.4} s  {:<9} F_X = {:.3} N  alpha_V_dot = {:.3} m/s",
                impact.t, impact.kind, impact.f_x, impact.contact_speed
            );
        }
        for release in &summary.releases {
            println!(
                "  release t = {:.4} s  theta = {:.2} deg",
                release.t,
                release.theta.to_degrees()
            );
        }
        for (phase, fx, n, min, max, count) in &forces.rows {
            let k = *count as f64;
            println!(
                "  {phase:<8} mean F_X = {:6.3} N  mean contact force = {:6.3} N  range [{:6.3}, {:6.3}] N  ({count} ticks)",
                fx / k,
                n / k,
                min,
                max
            );
        }
    }
}
