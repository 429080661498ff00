//! The machine-readable run summary (`--summary-json`) and the human timeline.

use std::fmt::Write as _;

use dfmav_model::{ImpactKind, State};
use serde::Serialize;

use crate::plant::PlantEvent;
use crate::sim::{Outcome, Recorder, SimEvent, TickSample};

/// One impact.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImpactRecord {
    /// Time, s.
    pub t: f64,
    /// `F_X`, N.
    pub f_x: f64,
    /// `alpha_V_dot`, m/s.
    pub contact_speed: f64,
    /// `c_R`.
    pub restitution: f64,
    /// `"elastic"` or `"inelastic"`.
    pub kind: &'static str,
    /// Kinetic energy before, J.
    pub energy_before: f64,
    /// Kinetic energy after, J.
    pub energy_after: f64,
}

/// One release.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReleaseRecord {
    /// Time, s.
    pub t: f64,
    /// Pitch, rad.
    pub theta: f64,
}

/// One mode switch.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModeSwitchRecord {
    /// Time, s.
    pub t: f64,
    /// `"FF"` or `"VI"`.
    pub from: &'static str,
    /// `"FF"` or `"VI"`.
    pub to: &'static str,
}

/// One controller fault.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FaultRecord {
    /// Time, s.
    pub t: f64,
    /// The fault's name.
    pub kind: &'static str,
}

/// One resting contact.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RestRecord {
    /// Time, s.
    pub t: f64,
    /// `"zeno"` or `"slow_approach"`.
    pub cause: crate::plant::RestCause,
    /// Approach speed, m/s.
    pub contact_speed: f64,
}

/// One visit of a phase, with its largest tracking errors.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhaseRecord {
    /// Phase name.
    pub phase: String,
    /// Entry time, s.
    pub start: f64,
    /// Exit time (or end of run), s.
    pub end: f64,
    /// Largest `|x - x*|` in free flight, m.
    pub max_error_x: f64,
    /// Largest `|z - z*|` in free flight, m.
    pub max_error_z: f64,
    /// Largest `|theta - theta*|`, rad.
    pub max_error_theta: f64,
    /// Largest `|beta - beta*|` in contact, m.
    pub max_error_beta: f64,
}

/// The run summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Impacts in time order.
    pub impacts: Vec<ImpactRecord>,
    /// Releases.
    pub releases: Vec<ReleaseRecord>,
    /// Plant mode switches.
    pub mode_switches: Vec<ModeSwitchRecord>,
    /// Controller faults.
    pub faults: Vec<FaultRecord>,
    /// Why the run ended: `completed`, `geometry_failure`, `painleve`, `non_finite`, `zeno`.
    pub termination: &'static str,
    /// Every applied input was inside the box.
    pub input_box_ok: bool,
    /// Every state and command was finite.
    pub finite: bool,
    /// The final true state (`x, xdot, z, zdot, theta, thetadot`).
    pub final_state: State<f64>,
    /// When the run ended, s.
    pub end_time: f64,
    /// Resting contacts (no impact).
    pub rests: Vec<RestRecord>,
    /// Phase visits with their largest tracking errors.
    pub phases: Vec<PhaseRecord>,
}

impl Summary {
    /// `true` when the run completed without a controller fault.
    #[must_use]
    pub fn succeeded(&self) -> bool {
        self.termination == "completed" && self.faults.is_empty()
    }

    /// The human timeline.
    #[must_use]
    pub fn timeline(&self) -> String {
        let mut lines: Vec<(f64, String)> = Vec::new();
        for i in &self.impacts {
            lines.push((
                i.t,
                format!(
                    "impact   {:<9} F_X = {:+.3} N, contact speed = {:.3} m/s, c_R = {}, energy {:.4} -> {:.4} J",
                    i.kind, i.f_x, i.contact_speed, i.restitution, i.energy_before, i.energy_after
                ),
            ));
        }
        for r in &self.rests {
            lines.push((
                r.t,
                format!(
                    "rest     resting contact ({:?}), approach speed {:.2e} m/s",
                    r.cause, r.contact_speed
                ),
            ));
        }
        for r in &self.releases {
            lines.push((
                r.t,
                format!("release  theta = {:+.2} deg", r.theta.to_degrees()),
            ));
        }
        for m in &self.mode_switches {
            lines.push((m.t, format!("mode     {} -> {}", m.from, m.to)));
        }
        for f in &self.faults {
            lines.push((f.t, format!("FAULT    {}", f.kind)));
        }
        for p in &self.phases {
            lines.push((
                p.start,
                format!(
                    "phase    {:<17} (until {:7.3} s)  max |x~| {:.4} m  |z~| {:.4} m  |theta~| {:.4} rad  |beta~| {:.4} m",
                    p.phase, p.end, p.max_error_x, p.max_error_z, p.max_error_theta, p.max_error_beta
                ),
            ));
        }
        lines.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut out = String::new();
        for (t, line) in lines {
            let _ = writeln!(out, "{t:10.6} s  {line}");
        }
        let _ = writeln!(
            out,
            "{:10.6} s  end      {} (inputs inside the box: {}, finite: {})",
            self.end_time, self.termination, self.input_box_ok, self.finite
        );
        out
    }
}

/// Builds a [`Summary`] as the run goes.
#[derive(Clone, Debug, Default)]
pub struct SummaryBuilder {
    phase_names: Vec<String>,
    impacts: Vec<ImpactRecord>,
    releases: Vec<ReleaseRecord>,
    mode_switches: Vec<ModeSwitchRecord>,
    faults: Vec<FaultRecord>,
    rests: Vec<RestRecord>,
    phases: Vec<PhaseRecord>,
}

impl SummaryBuilder {
    /// A builder that names phases from the plan.
    #[must_use]
    pub fn new(phase_names: Vec<String>) -> Self {
        Self {
            phase_names,
            ..Self::default()
        }
    }

    fn name(&self, phase: u8) -> String {
        self.phase_names
            .get(usize::from(phase))
            .cloned()
            .unwrap_or_else(|| format!("phase {phase}"))
    }

    fn open_phase(&mut self, phase: u8, t: f64) {
        if let Some(last) = self.phases.last_mut() {
            last.end = t;
        }
        let name = self.name(phase);
        self.phases.push(PhaseRecord {
            phase: name,
            start: t,
            end: t,
            max_error_x: 0.0,
            max_error_z: 0.0,
            max_error_theta: 0.0,
            max_error_beta: 0.0,
        });
    }

    /// Finishes the summary.
    #[must_use]
    pub fn finish(mut self, outcome: &Outcome) -> Summary {
        if let Some(last) = self.phases.last_mut() {
            last.end = outcome.end_time;
        }
        Summary {
            impacts: self.impacts,
            releases: self.releases,
            mode_switches: self.mode_switches,
            faults: self.faults,
            termination: outcome.termination.name(),
            input_box_ok: outcome.input_box_ok,
            finite: outcome.finite,
            final_state: outcome.final_state,
            end_time: outcome.end_time,
            rests: self.rests,
            phases: self.phases,
        }
    }
}

impl Recorder for SummaryBuilder {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), crate::SimError> {
        let telemetry = sample.telemetry;
        if self.phases.is_empty() {
            self.open_phase(telemetry.phase, sample.time_nanos as f64 * 1e-9);
        }
        if let Some(visit) = self.phases.last_mut() {
            let e = &telemetry.error;
            let c = &telemetry.contact_error;
            visit.max_error_x = visit.max_error_x.max(e.x.abs());
            visit.max_error_z = visit.max_error_z.max(e.z.abs());
            visit.max_error_theta = visit.max_error_theta.max(e.theta.abs()).max(c.theta.abs());
            visit.max_error_beta = visit.max_error_beta.max(c.beta.abs());
        }
        Ok(())
    }

    fn event(&mut self, event: &SimEvent) -> Result<(), crate::SimError> {
        match *event {
            SimEvent::Plant(PlantEvent::Impact(i)) => self.impacts.push(ImpactRecord {
                t: i.t,
                f_x: i.lateral_force,
                contact_speed: i.contact_speed,
                restitution: i.restitution,
                kind: match i.kind {
                    ImpactKind::Elastic => "elastic",
                    ImpactKind::Inelastic => "inelastic",
                },
                energy_before: i.energy_before,
                energy_after: i.energy_after,
            }),
            SimEvent::Plant(PlantEvent::Rest {
                t,
                cause,
                contact_speed,
                ..
            }) => self.rests.push(RestRecord {
                t,
                cause,
                contact_speed,
            }),
            SimEvent::Plant(PlantEvent::Release { t, theta, .. }) => {
                self.releases.push(ReleaseRecord { t, theta });
            }
            SimEvent::ModeSwitch { t, from, to } => self.mode_switches.push(ModeSwitchRecord {
                t,
                from: from.name(),
                to: to.name(),
            }),
            SimEvent::PhaseChange { t, to, .. } => self.open_phase(to, t),
            SimEvent::Fault { t, kind } => self.faults.push(FaultRecord {
                t,
                kind: kind.name(),
            }),
            SimEvent::EnergyGain { .. } | SimEvent::Termination { .. } => {}
        }
        Ok(())
    }
}
