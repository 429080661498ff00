//! One run's outcome as a CSV row (`docs/sweeps.md`, "The results CSV").

use dfmav_sim::summary::Summary;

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
pub const OUTCOME_COLUMNS: [&str; 20] = [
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
    "max_step_theta_ref",
    "end_time",
    "error",
];

/// The type of an outcome column ([`OUTCOME_KINDS`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CellKind {
    /// `true` or `false`.
    Flag,
    /// A whole number.
    Count,
    /// A floating-point number.
    Number,
    /// Text.
    Text,
}

/// The type of each outcome column, in the order of [`OUTCOME_COLUMNS`].
pub const OUTCOME_KINDS: [CellKind; 20] = {
    use CellKind::{Count, Flag, Number, Text};
    [
        Text, Flag, Text, Number, Count, Count, Count, Number, Number, Number, Flag, Text, Text,
        Number, Number, Number, Number, Number, Number, Text,
    ]
};

/// One cell of a row, typed; [`Cell::csv`] is its CSV text.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    /// No value (the outcome of a run that did not run, a contact time without contact).
    Empty,
    /// A [`CellKind::Flag`].
    Flag(bool),
    /// A [`CellKind::Count`].
    Count(u64),
    /// A [`CellKind::Number`].
    Number(f64),
    /// A [`CellKind::Text`].
    Text(String),
}

impl Cell {
    /// The CSV text: numbers in the shortest form that parses back to the same `f64` (so CSVs
    /// are bit-identical), `Empty` as an empty cell.
    #[must_use]
    pub fn csv(&self) -> String {
        match self {
            Self::Empty => String::new(),
            Self::Flag(b) => b.to_string(),
            Self::Count(n) => n.to_string(),
            Self::Number(x) => format!("{x}"),
            Self::Text(t) => t.clone(),
        }
    }
}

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

    /// The outcome columns as CSV text, in the order of [`OUTCOME_COLUMNS`].
    #[must_use]
    pub fn columns(&self) -> Vec<String> {
        self.cells().iter().map(Cell::csv).collect()
    }

    /// The outcome columns, typed as [`OUTCOME_KINDS`] says (or [`Cell::Empty`]), in the order
    /// of [`OUTCOME_COLUMNS`].
    #[must_use]
    pub fn cells(&self) -> Vec<Cell> {
        let mut out = vec![Cell::Text(self.status.name().to_owned())];
        let Some(s) = &self.summary else {
            out.extend((1..OUTCOME_COLUMNS.len() - 1).map(|_| Cell::Empty));
            out.push(Cell::Text(self.error.clone()));
            return out;
        };
        let number = |x: Option<f64>| x.map_or(Cell::Empty, Cell::Number);
        let first_impact = s.impacts.first();
        let first_rest = s.rests.first();
        let (first_contact, first_time) = match (first_impact, first_rest) {
            (Some(i), Some(r)) if r.t < i.t => ("rest", Some(r.t)),
            (Some(i), _) => (i.kind, Some(i.t)),
            (None, Some(r)) => ("rest", Some(r.t)),
            (None, None) => ("none", None),
        };
        let rebounds = s.impacts.iter().filter(|i| i.kind == "elastic").count() as u64
            + s.counts.impacts.saturating_sub(s.impacts.len() as u64);
        let min_ratio = s
            .impacts
            .iter()
            .filter(|i| i.contact_speed > 0.0)
            .map(|i| i.f_x / i.contact_speed)
            .reduce(f64::min);
        let max = |f: fn(&dfmav_sim::summary::PhaseRecord) -> f64| {
            Cell::Number(s.phases.iter().map(f).fold(0.0, f64::max))
        };
        out.push(Cell::Flag(self.docked_first_contact()));
        out.push(Cell::Text(first_contact.to_owned()));
        out.push(number(first_time));
        out.push(Cell::Count(s.counts.impacts));
        out.push(Cell::Count(rebounds));
        out.push(Cell::Count(s.counts.rests));
        out.push(number(min_ratio));
        out.push(number(first_impact.map(|i| i.f_x)));
        out.push(number(first_impact.map(|i| i.contact_speed)));
        out.push(Cell::Flag(s.counts.releases > 0));
        out.push(Cell::Text(s.termination.name().to_owned()));
        out.push(Cell::Text(
            s.faults
                .iter()
                .map(|f| f.kind)
                .collect::<Vec<_>>()
                .join("|"),
        ));
        out.push(max(|p| p.max_error_x));
        out.push(max(|p| p.max_error_z));
        out.push(max(|p| p.max_error_theta));
        out.push(max(|p| p.max_error_beta));
        // SPEC 13: only the `rotate` phase may demand a fast attitude change.
        out.push(Cell::Number(
            s.phases
                .iter()
                .filter(|p| p.phase != "rotate")
                .map(|p| p.max_step_theta_ref)
                .fold(0.0, f64::max),
        ));
        out.push(Cell::Number(s.end_time));
        out.push(Cell::Text(self.error.clone()));
        out
    }
}
