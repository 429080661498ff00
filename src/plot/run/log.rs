//! A run's log read for its figures: the states, the events and the phase visits.

use std::collections::BTreeMap;
use std::path::Path;

use dfmav_log::review::{self, nested, number, text};
use dfmav_model::Params;

use super::Marker;
use super::{FAULT, IMPACT, PHASE, RELEASE};

/// One `/dfmav/state` message, the fields the figures use (SI units, angles in rad).
#[derive(Clone, Copy, Debug)]
pub(super) struct Sample {
    pub(super) t: f64,
    pub(super) contact: bool,
    pub(super) phase: u32,
    pub(super) x: f64,
    pub(super) xdot: f64,
    pub(super) z: f64,
    pub(super) zdot: f64,
    pub(super) theta: f64,
    pub(super) thetadot: f64,
    pub(super) x_ref: f64,
    pub(super) z_ref: f64,
    pub(super) theta_ref: f64,
    pub(super) x_err: f64,
    pub(super) z_err: f64,
    pub(super) theta_err: f64,
    /// `alpha_V`, the contact point's horizontal position, m.
    pub(super) alpha_v: f64,
    pub(super) beta: f64,
    pub(super) beta_ref: f64,
    pub(super) beta_err: f64,
    /// The commanded `u_M` (before saturation and lag), N.
    pub(super) thrust_cmd: f64,
    /// The commanded `u_F` (before saturation and rate limit), rad.
    pub(super) flap_cmd: f64,
    /// The applied `u_M`, N.
    pub(super) thrust: f64,
    /// The applied `u_F`, rad.
    pub(super) flap: f64,
    pub(super) f_x: f64,
    /// The wall's force in contact (`F_X + d_x` in `paper` fidelity, `N` in `rigid`), N;
    /// `NaN` when the message has none (free flight).
    pub(super) normal_force: f64,
}

impl Sample {
    pub(super) fn of(m: &review::LoggedMessage) -> Self {
        let f = |name: &str| number(m, name).unwrap_or(f64::NAN);
        Self {
            t: f("t"),
            contact: text(m, "mode") == "contact",
            phase: number(m, "phase").unwrap_or(0.0) as u32,
            x: f("x"),
            xdot: f("xdot"),
            z: f("z"),
            zdot: f("zdot"),
            theta: f("theta"),
            thetadot: f("thetadot"),
            x_ref: f("x_ref"),
            z_ref: f("z_ref"),
            theta_ref: f("theta_ref"),
            x_err: f("x_err"),
            z_err: f("z_err"),
            theta_err: f("theta_err"),
            alpha_v: f("alpha_v"),
            beta: f("beta"),
            beta_ref: f("beta_ref"),
            beta_err: f("beta_err"),
            thrust_cmd: f("thrust_cmd"),
            flap_cmd: f("flap_cmd"),
            thrust: f("thrust"),
            flap: f("flap"),
            f_x: f("f_x"),
            normal_force: if m.has_field_by_name("normal_force") {
                f("normal_force")
            } else {
                f64::NAN
            },
        }
    }
}

/// One `/dfmav/estimate` message, the fields the estimate figure uses.
#[derive(Clone, Copy, Debug)]
pub(super) struct EstimateSample {
    pub(super) t: f64,
    pub(super) valid: bool,
    pub(super) x: f64,
    pub(super) xdot: f64,
    pub(super) z: f64,
    pub(super) zdot: f64,
    pub(super) theta: f64,
    /// The covariance's diagonal `x, z, xdot, zdot, theta` at the filter's horizon.
    pub(super) var: [f64; 5],
    /// The last fix's innovations `(x, z, theta)`, m and rad.
    pub(super) innovations: [f64; 3],
    pub(super) fused: u64,
    pub(super) rejections: u64,
    /// `b_g` (rad/s), `b_ax`, `b_az` (m/s^2).
    pub(super) biases: [f64; 3],
    pub(super) wall: f64,
}

impl EstimateSample {
    fn of(m: &review::LoggedMessage) -> Self {
        let f = |name: &str| number(m, name).unwrap_or(f64::NAN);
        Self {
            t: f("t"),
            valid: text(m, "status") == "valid",
            x: f("x"),
            xdot: f("xdot"),
            z: f("z"),
            zdot: f("zdot"),
            theta: f("theta"),
            var: ["var_x", "var_z", "var_xdot", "var_zdot", "var_theta"].map(f),
            innovations: ["innovation_x", "innovation_z", "innovation_theta"].map(f),
            fused: number(m, "fused").unwrap_or(0.0) as u64,
            rejections: number(m, "rejections").unwrap_or(0.0) as u64,
            biases: ["bias_gyro", "bias_accel_x", "bias_accel_z"].map(f),
            wall: f("wall"),
        }
    }
}

/// One `/dfmav/events` message.
#[derive(Clone, Debug)]
pub(super) struct LoggedEvent {
    pub(super) t: f64,
    pub(super) kind: String,
    pub(super) name: String,
    /// `F_X` the plant used (impact, rest), N.
    pub(super) f_x: Option<f64>,
    /// `alpha_V_dot` before (impact, rest), m/s.
    pub(super) contact_speed: Option<f64>,
    /// `(x, z, theta)` before the reset (impact).
    pub(super) before: Option<(f64, f64, f64)>,
}

/// A run of consecutive states in one phase.
#[derive(Clone, Debug)]
pub(super) struct Visit {
    pub(super) name: String,
    /// Index of the first state and one past the last.
    pub(super) states: (usize, usize),
    /// Most of its states in wall contact.
    pub(super) contact: bool,
}

/// What the figures are drawn from.
pub(super) struct RunLog {
    pub(super) stem: String,
    pub(super) scenario_name: String,
    pub(super) samples: Vec<Sample>,
    /// `/dfmav/estimate` (a run whose computer estimates its state; empty otherwise).
    pub(super) estimates: Vec<EstimateSample>,
    pub(super) events: Vec<LoggedEvent>,
    pub(super) visits: Vec<Visit>,
    pub(super) params: Option<Params<f64>>,
    pub(super) rigid: bool,
    /// Why the log is incomplete (cut short, or no termination logged).
    pub(super) incomplete: Option<String>,
}

impl RunLog {
    pub(super) fn read(path: &Path) -> Result<Self, String> {
        let mut samples = Vec::new();
        let mut estimates = Vec::new();
        let mut events = Vec::new();
        let mut phase_names: BTreeMap<u32, String> = BTreeMap::new();
        let contents = review::read_log(
            path,
            &[
                "/dfmav/state",
                "/dfmav/events",
                "/dfmav/supervisor",
                "/dfmav/estimate",
            ],
            |topic, m| match topic {
                "/dfmav/state" => samples.push(Sample::of(m)),
                "/dfmav/estimate" => estimates.push(EstimateSample::of(m)),
                "/dfmav/events" => {
                    let before = nested(m, "before").map(|b| {
                        let f = |name: &str| number(&b, name).unwrap_or(f64::NAN);
                        (f("x"), f("z"), f("theta"))
                    });
                    let optional =
                        |name: &str| m.has_field_by_name(name).then(|| number(m, name)).flatten();
                    events.push(LoggedEvent {
                        t: number(m, "t").unwrap_or(f64::NAN),
                        kind: text(m, "kind"),
                        name: text(m, "name"),
                        f_x: optional("f_x"),
                        contact_speed: optional("contact_speed"),
                        before,
                    });
                }
                _ => {
                    let phase = number(m, "phase").unwrap_or(0.0) as u32;
                    phase_names
                        .entry(phase)
                        .or_insert_with(|| text(m, "phase_name"));
                }
            },
        )
        .map_err(|e| e.to_string())?;
        samples.retain(|s| s.t.is_finite());
        estimates.retain(|e| e.t.is_finite());
        events.sort_by(|a, b| a.t.total_cmp(&b.t));
        let mut visits: Vec<Visit> = Vec::new();
        let mut start = 0;
        for k in 1..=samples.len() {
            let boundary = match (samples.get(k), samples.get(k - 1)) {
                (Some(next), Some(previous)) => next.phase != previous.phase,
                _ => true,
            };
            if boundary {
                let span = samples.get(start..k).unwrap_or_default();
                let phase = span.first().map_or(0, |s| s.phase);
                let in_contact = span.iter().filter(|s| s.contact).count();
                visits.push(Visit {
                    name: phase_names
                        .get(&phase)
                        .filter(|n| !n.is_empty())
                        .cloned()
                        .unwrap_or_else(|| format!("phase {phase}")),
                    states: (start, k),
                    contact: 2 * in_contact > span.len(),
                });
                start = k;
            }
        }
        let terminated = events.iter().any(|e| e.kind == "termination");
        let last = samples.last().map_or(0.0, |s| s.t);
        let incomplete = match (&contents.damage, terminated) {
            (Some(damage), _) => Some(format!("log cut short at t = {last:.3} s ({damage})")),
            (None, false) => Some(format!("no termination logged; last state t = {last:.3} s")),
            (None, true) => None,
        };
        let scenario = dfmav_scenario::scenario_of(&contents.metadata);
        Ok(Self {
            stem: path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("run")
                .to_owned(),
            scenario_name: contents
                .metadata
                .get("name")
                .cloned()
                .unwrap_or_else(|| "run".to_owned()),
            rigid: contents.metadata.get("fidelity").map(String::as_str) == Some("rigid"),
            params: scenario.map(|s| s.config.truth),
            samples,
            estimates,
            events,
            visits,
            incomplete,
        })
    }

    pub(super) fn span(&self) -> (f64, f64) {
        let first = self.samples.first().map_or(0.0, |s| s.t);
        let last = self.samples.last().map_or(1.0, |s| s.t);
        if last > first {
            (first, last)
        } else {
            (first, first + 1.0)
        }
    }

    pub(super) fn impacts(&self) -> impl Iterator<Item = &LoggedEvent> {
        self.events.iter().filter(|e| e.kind == "impact")
    }

    pub(super) fn releases(&self) -> impl Iterator<Item = &LoggedEvent> {
        self.events.iter().filter(|e| e.kind == "release")
    }

    /// The states from `t0` to `t1` (s).
    pub(super) fn states_in(&self, (t0, t1): (f64, f64)) -> &[Sample] {
        let a = self.samples.partition_point(|s| s.t < t0);
        let b = self.samples.partition_point(|s| s.t <= t1);
        self.samples.get(a..b).unwrap_or_default()
    }

    /// Intervals of wall contact, s.
    pub(super) fn contact_bands(&self) -> Vec<(f64, f64)> {
        let mut bands = Vec::new();
        let mut start: Option<f64> = None;
        for s in &self.samples {
            match (s.contact, start) {
                (true, None) => start = Some(s.t),
                (false, Some(from)) => {
                    bands.push((from, s.t));
                    start = None;
                }
                _ => {}
            }
        }
        if let (Some(from), Some(last)) = (start, self.samples.last()) {
            bands.push((from, last.t));
        }
        bands
    }

    /// The events as labelled markers (impacts numbered), with the phase starts when asked.
    pub(super) fn markers(&self, phases: bool) -> Vec<Marker> {
        let mut markers = Vec::new();
        let mut impacts = 0;
        // A fault raised at every tick is one marker, at its first time, with its count.
        let mut faults: BTreeMap<&str, usize> = BTreeMap::new();
        for e in self.events.iter().filter(|e| e.kind == "fault") {
            *faults.entry(e.name.as_str()).or_default() += 1;
        }
        let mut seen_faults = std::collections::BTreeSet::new();
        for e in &self.events {
            if e.kind == "fault" && !seen_faults.insert(e.name.as_str()) {
                continue;
            }
            let (label, colour) = match e.kind.as_str() {
                "impact" => {
                    impacts += 1;
                    (format!("impact {impacts} ({})", e.name), IMPACT)
                }
                "rest" => ("resting contact".to_owned(), IMPACT),
                "release" => ("release".to_owned(), RELEASE),
                "fault" => match faults.get(e.name.as_str()) {
                    Some(&n) if n > 1 => (format!("fault: {} (x{n} from here)", e.name), FAULT),
                    _ => (format!("fault: {}", e.name), FAULT),
                },
                "goal" => ("goal reached".to_owned(), RELEASE),
                // `completed`: a log of an earlier version that reached its duration.
                "termination" if !matches!(e.name.as_str(), "mission_complete" | "completed") => {
                    (format!("end: {}", e.name), FAULT)
                }
                _ => continue,
            };
            markers.push(Marker {
                t: e.t,
                label,
                colour,
                faint: false,
            });
        }
        if phases {
            for v in &self.visits {
                if let Some(s) = self.samples.get(v.states.0) {
                    markers.push(Marker {
                        t: s.t,
                        label: v.name.clone(),
                        colour: PHASE,
                        faint: true,
                    });
                }
            }
        }
        markers.sort_by(|a, b| a.t.total_cmp(&b.t));
        markers
    }

    pub(super) fn title(&self, what: &str) -> String {
        format!("{}: {what}", self.scenario_name)
    }
}
