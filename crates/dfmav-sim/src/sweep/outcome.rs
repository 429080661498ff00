//! One run's outcome as a CSV row (`docs/sweeps.md`, "The results CSV").

use crate::summary::Summary;

/// How a run of a sweep ended, as far as the sweep is concerned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Status {
    /// The run completed without a controller fault.
    Ok,
    /// The run ended with a controller fault or a plant failure (see `termination`, `faults`).
    Failed,
    /// The scenario of the run is invalid (a drawn value out of range): not run.
    Invalid,
    /// The simulator returned an error or panicked: the message is in `error`.
    Error,
}

impl Status {
    /// The name written to the CSV: `ok`, `failed`, `invalid`, `error`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Failed => "failed",
            Self::Invalid => "invalid",
            Self::Error => "error",
        }
    }
}

/// The outcome columns of a row, in order (after `run`, `seed` and the varied keys).
pub const OUTCOME_COLUMNS: [&str; 19] = [
    "status",
    "docked_first_contact",
    "first_contact",
    "first_contact_time",
    "impacts",
    "rebounds",
    "rests",
    "min_fx_over_speed",
    "first_fx",
    "first_contact_speed",
    "released",
    "termination",
    "faults",
    "max_error_x",
    "max_error_z",
    "max_error_theta",
    "max_error_beta",
    "end_time",
    "error",
];

/// What a row says about a run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome {
    /// The status.
    pub status: Status,
    /// The summary, when the run ran.
    pub summary: Option<Summary>,
    /// The message of an invalid scenario or a simulator error.
    pub error: String,
}

fn number(value: f64) -> String {
    // `{}` prints the shortest text that parses back to the same f64: bit-identical CSVs.
    format!("{value}")
}

impl RunOutcome {
    /// The run docked on its first contact: the first contact was an inelastic impact or a
    /// resting contact, not a rebound.
    #[must_use]
    pub fn docked_first_contact(&self) -> bool {
        self.summary.as_ref().is_some_and(|s| {
            let impact = s.impacts.first().map(|i| (i.t, i.kind == "inelastic"));
            let rest = s.rests.first().map(|r| (r.t, true));
            match (impact, rest) {
                (Some(i), Some(r)) => {
                    if r.0 < i.0 {
                        true
                    } else {
                        i.1
                    }
                }
                (Some((_, docked)), None) => docked,
                (None, Some(_)) => true,
                (None, None) => false,
            }
        })
    }

    /// The outcome columns, in the order of [`OUTCOME_COLUMNS`].
    #[must_use]
    pub fn columns(&self) -> Vec<String> {
        let mut out = vec![self.status.name().to_owned()];
        let Some(s) = &self.summary else {
            out.extend((1..OUTCOME_COLUMNS.len() - 1).map(|_| String::new()));
            out.push(self.error.clone());
            return out;
        };
        let first_impact = s.impacts.first();
        let first_rest = s.rests.first();
        let (first_contact, first_time) = match (first_impact, first_rest) {
            (Some(i), Some(r)) if r.t < i.t => ("rest", number(r.t)),
            (Some(i), _) => (i.kind, number(i.t)),
            (None, Some(r)) => ("rest", number(r.t)),
            (None, None) => ("none", String::new()),
        };
        let rebounds = s.impacts.iter().filter(|i| i.kind == "elastic").count() as u64
            + s.counts.impacts.saturating_sub(s.impacts.len() as u64);
        let min_ratio = s
            .impacts
            .iter()
            .filter(|i| i.contact_speed > 0.0)
            .map(|i| i.f_x / i.contact_speed)
            .reduce(f64::min);
        let max = |f: fn(&crate::summary::PhaseRecord) -> f64| {
            number(s.phases.iter().map(f).fold(0.0, f64::max))
        };
        out.push(self.docked_first_contact().to_string());
        out.push(first_contact.to_owned());
        out.push(first_time);
        out.push(s.counts.impacts.to_string());
        out.push(rebounds.to_string());
        out.push(s.counts.rests.to_string());
        out.push(min_ratio.map(number).unwrap_or_default());
        out.push(first_impact.map(|i| number(i.f_x)).unwrap_or_default());
        out.push(
            first_impact
                .map(|i| number(i.contact_speed))
                .unwrap_or_default(),
        );
        out.push((s.counts.releases > 0).to_string());
        out.push(s.termination.name().to_owned());
        out.push(
            s.faults
                .iter()
                .map(|f| f.kind)
                .collect::<Vec<_>>()
                .join("|"),
        );
        out.push(max(|p| p.max_error_x));
        out.push(max(|p| p.max_error_z));
        out.push(max(|p| p.max_error_theta));
        out.push(max(|p| p.max_error_beta));
        out.push(number(s.end_time));
        out.push(self.error.clone());
        out
    }
}
