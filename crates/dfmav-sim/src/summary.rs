//! The machine-readable run summary (`--summary-json`) and the human timeline.

use std::fmt::Write as _;

use dfmav_model::{ImpactKind, State};
use serde::Serialize;

use crate::plant::PlantEvent;
use crate::record::{Outcome, Recorder, SimEvent, Termination, TickSample};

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

/// One kind of controller fault: raised `count` times, first at `t`, last at `last`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FaultRecord {
    /// First time, s.
    pub t: f64,
    /// The fault's name.
    pub kind: &'static str,
    /// How many times it was raised.
    pub count: u64,
    /// Last time, s.
    pub last: f64,
}

/// Records of one kind kept in a summary; the rest are counted ([`Counts`]). This bounds a
/// run's memory whatever its length.
pub const MAX_RECORDS: usize = 1000;

/// Records of one kind the timeline prints; the rest are summed up in one line.
pub const MAX_TIMELINE_RECORDS: usize = 50;

/// How many records of each kind the run produced (the summary keeps the first
/// [`MAX_RECORDS`]).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Impacts.
    pub impacts: u64,
    /// Releases.
    pub releases: u64,
    /// Mode switches.
    pub mode_switches: u64,
    /// Faults raised (every time, all kinds).
    pub faults: u64,
    /// Resting contacts.
    pub rests: u64,
    /// Phase visits.
    pub phases: u64,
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
    /// Largest one-tick change of the pitch reference `theta*` over the ticks of the visit, rad
    /// (the change into the visit's first tick, across the switch, included).
    pub max_step_theta_ref: f64,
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
    /// Controller faults, one record per kind.
    pub faults: Vec<FaultRecord>,
    /// Why the run ended ([`Termination::name`]): `mission_complete`, `timed_out`, a
    /// controller fault's name, `geometry_failure`, `painleve`, `non_finite`, `zeno`,
    /// `interrupted`, `link_lost`, `link_timeout`, `invalid_command`.
    pub termination: Termination,
    /// The phase the run ended in (for `timed_out`, the phase the duration ran out in).
    pub final_phase: String,
    /// When the plan reached its goal, s (`None`: it did not, or its goal is the duration).
    pub goal_time: Option<f64>,
    /// Every applied input was inside the box.
    pub input_box_ok: bool,
    /// Every number the run logged and summarised was finite (a non-finite one is written as
    /// `null` in this JSON).
    pub finite: bool,
    /// How many records of each kind there were (the lists keep the first [`MAX_RECORDS`]).
    pub counts: Counts,
    /// The final true state (`x, xdot, z, zdot, theta, thetadot`).
    pub final_state: State<f64>,
    /// When the run ended, s.
    pub end_time: f64,
    /// Resting contacts (no impact).
    pub rests: Vec<RestRecord>,
    /// Phase visits with their largest tracking errors.
    pub phases: Vec<PhaseRecord>,
    /// A HIL run's link: requests, retries, corrupted and stale frames, round trips (absent
    /// in process).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<crate::remote::LinkStats>,
}

impl Summary {
    /// `true` when the plan reached its goal without a controller fault: the run ended in
    /// `mission_complete`.
    #[must_use]
    pub fn succeeded(&self) -> bool {
        self.termination == Termination::MissionComplete
    }

    /// `true` when the duration ended before the plan reached its goal, without a fault.
    #[must_use]
    pub fn timed_out(&self) -> bool {
        matches!(self.termination, Termination::TimedOut(_))
    }

    /// The human timeline.
    #[must_use]
    pub fn timeline(&self) -> String {
        let mut lines: Vec<(f64, String)> = Vec::new();
        let mut more = Vec::new();
        let mut note = |what: &str, kept: usize, total: u64| {
            let shown = kept.min(MAX_TIMELINE_RECORDS) as u64;
            if total > shown {
                more.push(format!("{} more {what}", total - shown));
            }
        };
        note("impacts", self.impacts.len(), self.counts.impacts);
        note("resting contacts", self.rests.len(), self.counts.rests);
        note("releases", self.releases.len(), self.counts.releases);
        note(
            "mode switches",
            self.mode_switches.len(),
            self.counts.mode_switches,
        );
        note("phase visits", self.phases.len(), self.counts.phases);
        for i in self.impacts.iter().take(MAX_TIMELINE_RECORDS) {
            lines.push((
                i.t,
                format!(
                    "impact   {:<9} F_X = {:+.3} N, contact speed = {:.3} m/s, c_R = {}, energy {:.4} -> {:.4} J",
                    i.kind, i.f_x, i.contact_speed, i.restitution, i.energy_before, i.energy_after
                ),
            ));
        }
        for r in self.rests.iter().take(MAX_TIMELINE_RECORDS) {
            lines.push((
                r.t,
                format!(
                    "rest     resting contact ({:?}), approach speed {:.2e} m/s",
                    r.cause, r.contact_speed
                ),
            ));
        }
        for r in self.releases.iter().take(MAX_TIMELINE_RECORDS) {
            lines.push((
                r.t,
                format!("release  theta = {:+.2} deg", r.theta.to_degrees()),
            ));
        }
        for m in self.mode_switches.iter().take(MAX_TIMELINE_RECORDS) {
            lines.push((m.t, format!("mode     {} -> {}", m.from, m.to)));
        }
        if let Some(t) = self.goal_time {
            lines.push((t, "GOAL     the plan reached its goal".to_owned()));
        }
        for f in &self.faults {
            let repeated = if f.count > 1 {
                format!(" ({} times, last at {:.6} s)", f.count, f.last)
            } else {
                String::new()
            };
            lines.push((f.t, format!("FAULT    {}{repeated}", f.kind)));
        }
        for p in self.phases.iter().take(MAX_TIMELINE_RECORDS) {
            lines.push((
                p.start,
                format!(
                    "phase    {:<17} (until {:7.3} s)  max |x~| {:.4} m  |z~| {:.4} m  |theta~| {:.4} rad  |beta~| {:.4} m  theta* step {:.2} deg",
                    p.phase,
                    p.end,
                    p.max_error_x,
                    p.max_error_z,
                    p.max_error_theta,
                    p.max_error_beta,
                    p.max_step_theta_ref.to_degrees()
                ),
            ));
        }
        lines.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut out = String::new();
        for (t, line) in lines {
            let _ = writeln!(out, "{t:10.6} s  {line}");
        }
        if !more.is_empty() {
            let _ = writeln!(
                out,
                "              ... {} (all counted in --summary-json)",
                more.join(", ")
            );
        }
        let ended = match self.termination {
            Termination::TimedOut(_) => format!("timed_out in `{}`", self.final_phase),
            termination => termination.name().to_owned(),
        };
        let _ = writeln!(
            out,
            "{:10.6} s  end      {ended} (inputs inside the box: {}, finite: {})",
            self.end_time, self.input_box_ok, self.finite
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
    counts: Counts,
    finite: bool,
    /// `theta*` of the last tick.
    last_theta_ref: Option<f64>,
    /// The phase of the last tick or phase change.
    last_phase: Option<u8>,
    goal_time: Option<f64>,
}

/// Keeps the first [`MAX_RECORDS`] of a kind.
fn keep<T>(list: &mut Vec<T>, count: &mut u64, record: T) {
    *count += 1;
    if list.len() < MAX_RECORDS {
        list.push(record);
    }
}

impl SummaryBuilder {
    /// A builder that names phases from the plan.
    #[must_use]
    pub fn new(phase_names: Vec<String>) -> Self {
        Self {
            phase_names,
            finite: true,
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
        self.counts.phases += 1;
        if self.phases.len() >= MAX_RECORDS {
            return;
        }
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
            max_step_theta_ref: 0.0,
        });
    }

    /// Finishes the summary.
    #[must_use]
    pub fn finish(mut self, outcome: &Outcome) -> Summary {
        if self.counts.phases <= MAX_RECORDS as u64
            && let Some(last) = self.phases.last_mut()
        {
            last.end = outcome.end_time;
        }
        let state = &outcome.final_state;
        let finite = self.finite
            && outcome.finite
            && outcome.end_time.is_finite()
            && state.is_finite()
            && self.phases.iter().all(|p| {
                [
                    p.start,
                    p.end,
                    p.max_error_x,
                    p.max_error_z,
                    p.max_error_theta,
                    p.max_error_beta,
                    p.max_step_theta_ref,
                ]
                .iter()
                .all(|v| v.is_finite())
            });
        let final_phase = self.last_phase.map(|p| self.name(p)).unwrap_or_default();
        Summary {
            impacts: self.impacts,
            releases: self.releases,
            mode_switches: self.mode_switches,
            faults: self.faults,
            termination: outcome.termination,
            final_phase,
            goal_time: self.goal_time,
            input_box_ok: outcome.input_box_ok,
            finite,
            counts: self.counts,
            final_state: outcome.final_state,
            end_time: outcome.end_time,
            rests: self.rests,
            phases: self.phases,
            link: None,
        }
    }
}

impl Recorder for SummaryBuilder {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), crate::SimError> {
        let telemetry = sample.telemetry;
        self.finite &= sample_is_finite(sample);
        if self.phases.is_empty() {
            self.open_phase(telemetry.phase, sample.time_nanos as f64 * 1e-9);
        }
        self.last_phase = Some(telemetry.phase);
        if self.counts.phases > MAX_RECORDS as u64 {
            return Ok(());
        }
        if let Some(visit) = self.phases.last_mut() {
            let e = &telemetry.error;
            let c = &telemetry.contact_error;
            visit.max_error_x = visit.max_error_x.max(e.x.abs());
            visit.max_error_z = visit.max_error_z.max(e.z.abs());
            visit.max_error_theta = visit.max_error_theta.max(e.theta.abs()).max(c.theta.abs());
            visit.max_error_beta = visit.max_error_beta.max(c.beta.abs());
            let theta_ref = telemetry.reference.theta;
            if let Some(last) = self.last_theta_ref {
                visit.max_step_theta_ref = visit.max_step_theta_ref.max((theta_ref - last).abs());
            }
            self.last_theta_ref = Some(theta_ref);
        }
        Ok(())
    }

    fn event(&mut self, event: &SimEvent) -> Result<(), crate::SimError> {
        match *event {
            SimEvent::Plant(PlantEvent::Impact(i)) => {
                self.finite &= [
                    i.t,
                    i.lateral_force,
                    i.contact_speed,
                    i.restitution,
                    i.energy_before,
                    i.energy_after,
                ]
                .iter()
                .all(|v| v.is_finite())
                    && i.before.is_finite()
                    && i.after.is_finite();
                let record = ImpactRecord {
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
                };
                keep(&mut self.impacts, &mut self.counts.impacts, record);
            }
            SimEvent::Plant(PlantEvent::Rest {
                t,
                cause,
                contact_speed,
                lateral_force,
                energy_before,
                energy_after,
            }) => {
                self.finite &= [t, contact_speed, lateral_force, energy_before, energy_after]
                    .iter()
                    .all(|v| v.is_finite());
                let record = RestRecord {
                    t,
                    cause,
                    contact_speed,
                };
                keep(&mut self.rests, &mut self.counts.rests, record);
            }
            SimEvent::Plant(PlantEvent::Release {
                t,
                theta,
                normal_force,
            }) => {
                self.finite &= t.is_finite() && theta.is_finite() && normal_force.is_finite();
                let record = ReleaseRecord { t, theta };
                keep(&mut self.releases, &mut self.counts.releases, record);
            }
            SimEvent::ModeSwitch { t, from, to } => {
                let record = ModeSwitchRecord {
                    t,
                    from: from.name(),
                    to: to.name(),
                };
                keep(
                    &mut self.mode_switches,
                    &mut self.counts.mode_switches,
                    record,
                );
            }
            SimEvent::PhaseChange { t, to, .. } => {
                self.last_phase = Some(to);
                self.open_phase(to, t);
            }
            SimEvent::Goal { t } => {
                self.finite &= t.is_finite();
                self.goal_time = Some(t);
            }
            SimEvent::Fault { t, kind } => {
                self.counts.faults += 1;
                let name = kind.name();
                match self.faults.iter_mut().find(|f| f.kind == name) {
                    Some(record) => {
                        record.count += 1;
                        record.last = t;
                    }
                    None => self.faults.push(FaultRecord {
                        t,
                        kind: name,
                        count: 1,
                        last: t,
                    }),
                }
            }
            SimEvent::EnergyGain { before, after, .. } => {
                self.finite &= before.is_finite() && after.is_finite();
            }
            // Counted by the link itself (`Summary::link`).
            SimEvent::Termination { .. } | SimEvent::Link { .. } => {}
        }
        Ok(())
    }
}

/// Every number of a tick that the log or the summary keeps is finite.
fn sample_is_finite(s: &TickSample<'_>) -> bool {
    let t = s.telemetry;
    s.truth.is_finite()
        && s.measured.is_finite()
        && t.reference.is_finite()
        && t.error.is_finite()
        && [
            s.applied.thrust,
            s.applied.flap,
            s.contact_point_x,
            s.lateral_force,
            s.normal_force.unwrap_or(0.0),
            t.command.thrust,
            t.command.flap,
            t.reference_input.thrust,
            t.reference_input.flap,
            t.law.value,
            t.law.rate,
            t.law.accel,
            t.contact_reference.beta,
            t.contact_reference.betadot,
            t.contact_error.theta,
            t.contact_error.beta,
        ]
        .iter()
        .all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use dfmav_control::{FaultKind, Telemetry};
    use dfmav_model::{Input, State};

    use super::*;

    fn sample(telemetry: &Telemetry<f64>, x: f64) -> TickSample<'_> {
        TickSample {
            time_nanos: 0,
            truth: State {
                x,
                ..State::default()
            },
            measured: State::default(),
            imu: None,
            fix: None,
            in_contact: false,
            impact_count: 0,
            applied: Input::default(),
            contact_point_x: 0.0,
            lateral_force: 0.0,
            normal_force: None,
            telemetry,
            estimate: None,
        }
    }

    fn outcome() -> Outcome {
        Outcome {
            termination: Termination::MissionComplete,
            end_time: 1.0,
            final_state: State::default(),
            input_box_ok: true,
            finite: true,
            faults: dfmav_control::FaultFlags::NONE,
        }
    }

    #[test]
    fn one_non_finite_logged_number_makes_the_summary_not_finite() {
        let telemetry = Telemetry::default();
        let mut clean = SummaryBuilder::new(vec!["a".into()]);
        clean.tick(&sample(&telemetry, 1.0)).unwrap();
        assert!(clean.finish(&outcome()).finite);
        let mut dirty = SummaryBuilder::new(vec!["a".into()]);
        dirty.tick(&sample(&telemetry, 1.0)).unwrap();
        dirty.tick(&sample(&telemetry, f64::NAN)).unwrap();
        dirty.tick(&sample(&telemetry, 1.0)).unwrap();
        assert!(!dirty.finish(&outcome()).finite);
        let mut event = SummaryBuilder::new(vec!["a".into()]);
        event
            .event(&SimEvent::EnergyGain {
                t: 0.5,
                before: 1.0,
                after: f64::INFINITY,
            })
            .unwrap();
        assert!(!event.finish(&outcome()).finite);
    }

    #[test]
    fn repeated_faults_are_one_record_and_records_are_bounded() {
        let mut builder = SummaryBuilder::new(vec!["a".into()]);
        for k in 0..100_000 {
            let t = f64::from(k) * 1e-3;
            builder
                .event(&SimEvent::Fault {
                    t,
                    kind: FaultKind::InvalidMeasurement,
                })
                .unwrap();
            builder
                .event(&SimEvent::PhaseChange { t, from: 0, to: 0 })
                .unwrap();
        }
        let summary = builder.finish(&outcome());
        assert_eq!(summary.faults.len(), 1);
        let record = &summary.faults[0];
        assert_eq!(
            (record.count, record.t, record.last),
            (100_000, 0.0, 99.999)
        );
        assert_eq!(summary.counts.faults, 100_000);
        assert_eq!(summary.phases.len(), MAX_RECORDS);
        assert_eq!(summary.counts.phases, 100_000);
        let timeline = summary.timeline();
        assert!(
            timeline.lines().count() < 2 * MAX_TIMELINE_RECORDS,
            "{timeline}"
        );
        assert!(timeline.contains("99950 more phase visits"), "{timeline}");
        assert!(
            timeline.contains("(100000 times, last at 99.999000 s)"),
            "{timeline}"
        );
    }
}
