//! Sweep files: a base scenario and variations of its keys by dotted path (the `--set`
//! mechanism, [`Override`]). `docs/sweeps.md` documents the format.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::error::SweepError;
use dfmav_scenario::{self as scenario, Override, OverrideError, Scenario, ScenarioError};
use dfmav_sim::rng::Rng;

/// The largest number of runs a sweep may have (grid points times draws).
pub const MAX_RUNS: u64 = 10_000_000;

/// The sweep file as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFileSpec {
    name: Option<String>,
    scenario: PathBuf,
    #[serde(default)]
    seed: u64,
    #[serde(default = "one")]
    draws: u64,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    vary: Vec<VarySpec>,
}

const fn one() -> u64 {
    1
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VarySpec {
    key: String,
    grid: Option<Vec<toml::Value>>,
    uniform: Option<[f64; 2]>,
    normal: Option<[f64; 2]>,
    choice: Option<Vec<toml::Value>>,
}

/// How one key varies.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// Every value in turn (the grid is the product of all grid variations).
    Grid(Vec<toml::Value>),
    /// A seeded draw, uniform in `[low, high)`.
    Uniform {
        /// Lower end.
        low: f64,
        /// Upper end.
        high: f64,
    },
    /// A seeded draw from a normal distribution.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation, >= 0.
        std: f64,
    },
    /// A seeded draw of one of the values, each equally likely.
    Choice(Vec<toml::Value>),
}

/// One varied key.
#[derive(Clone, Debug, PartialEq)]
pub struct Variation {
    /// The dotted key path, as for `--set` (`vehicle.wall_position`, `plan.phase[2].law.accel`).
    pub key: String,
    /// Its values.
    pub values: Values,
}

/// Why a variation cannot be used.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum VariationError {
    /// Its values are unusable: an empty list, a range that is not finite or is reversed.
    Values(String),
    /// Its key is not a dotted path.
    Key(OverrideError),
    /// A value makes the scenario invalid: a key the scenario does not have, a value of the
    /// wrong type or out of the key's range.
    Scenario(ScenarioError),
}

impl fmt::Display for VariationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Values(message) => f.write_str(message),
            Self::Key(e) => e.fmt(f),
            Self::Scenario(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for VariationError {}

/// Why [`Sweep::new`] refuses a sweep.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// No draws per grid point.
    #[error("must be at least 1")]
    Draws,
    /// Variation `index` (its `key`) is unusable.
    #[error("{key}: {error}")]
    Variation {
        /// Its place among the variations, from 0.
        index: usize,
        /// Its key.
        key: String,
        /// What is wrong (boxed: a scenario error is large).
        error: Box<VariationError>,
    },
    /// More than [`MAX_RUNS`] runs.
    #[error("{0} runs: more than {MAX_RUNS}; split the sweep")]
    TooManyRuns(u64),
    /// One key varied by two variations (the CSV would have two columns of that name, and the
    /// later variation would silently win).
    #[error("{key} is varied twice, by vary[{first}] and vary[{second}]: vary each key once")]
    Duplicate {
        /// The key.
        key: String,
        /// The first variation of it, from 0.
        first: usize,
        /// The second.
        second: usize,
    },
}

impl Variation {
    /// Checks the variation against the base scenario: lists are not empty, ranges are finite
    /// and ordered (`low <= high`, deviation >= 0), and every value it can take (every grid and
    /// choice value, both ends of a uniform range, the mean of a normal) makes a valid
    /// scenario, so a typo in a key or a value out of range fails before anything runs.
    ///
    /// # Errors
    /// The first problem found.
    pub fn check(&self, base: &Scenario) -> Result<(), VariationError> {
        let probes: Vec<toml::Value> = match &self.values {
            Values::Grid(v) | Values::Choice(v) => {
                if v.is_empty() {
                    return Err(VariationError::Values("the list of values is empty".into()));
                }
                v.clone()
            }
            &Values::Uniform { low, high } => {
                if !(low.is_finite() && high.is_finite() && low <= high) {
                    return Err(VariationError::Values(format!(
                        "uniform = [{low}, {high}]: expected two finite numbers, low <= high"
                    )));
                }
                vec![low.into(), high.into()]
            }
            &Values::Normal { mean, std } => {
                if !(mean.is_finite() && std.is_finite() && std >= 0.0) {
                    return Err(VariationError::Values(format!(
                        "normal = [{mean}, {std}]: expected [mean, standard deviation], finite, deviation >= 0"
                    )));
                }
                // The spread is checked like the mean: one deviation either side must be a
                // valid value (a draw further out is then a rare invalid run, not the rule).
                vec![mean.into(), (mean - std).into(), (mean + std).into()]
            }
        };
        for value in probes {
            let o = Override::new(&self.key, value).map_err(VariationError::Key)?;
            base.with_overrides(std::slice::from_ref(&o))
                .map_err(VariationError::Scenario)?;
        }
        Ok(())
    }
}

/// A parsed, checked sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The sweep file.
    pub file: PathBuf,
    /// Its name (`name`, or the file's stem).
    pub name: String,
    /// The base scenario, with the sweep's fixed `set` overrides applied.
    pub base: Scenario,
    /// Seed of the draws and of the runs' `run.seed`.
    pub seed: u64,
    /// Draws per grid point.
    pub draws: u64,
    /// The varied keys, in file order (the CSV's columns).
    pub variations: Vec<Variation>,
}

/// What one run of a sweep changes.
#[derive(Clone, Debug, PartialEq)]
pub struct RunPoint {
    /// The run's index, from 0.
    pub index: u64,
    /// The run's seed: its `run.seed` (sensor noise, turbulence) unless a variation sets that key.
    pub seed: u64,
    /// The value of each variation, in the order of [`Sweep::variations`].
    pub values: Vec<toml::Value>,
}

fn mix(seed: u64, draw: u64) -> u64 {
    // TOML integers are signed 64-bit: keep run seeds in 0..2^63 so `run.seed` accepts them.
    Rng::new(seed ^ draw.wrapping_mul(0x9E37_79B9_7F4A_7C15)).next_u64() >> 1
}

impl Sweep {
    /// Reads and checks a sweep file; its `scenario` is relative to the sweep file's folder.
    ///
    /// # Errors
    /// The file cannot be read, is not a valid sweep, names a scenario that is invalid, or
    /// varies a key to a value the scenario refuses (every grid and choice value and both ends
    /// of every draw range are checked before anything runs).
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let text = std::fs::read_to_string(path).map_err(|e| SweepError::File {
            file: path.to_path_buf(),
            place: "0:0".into(),
            message: format!("cannot read the file: {e}"),
        })?;
        Self::parse(&text, path)
    }

    /// Parses and checks sweep text; `file` locates the base scenario and is used in messages.
    ///
    /// # Errors
    /// As [`Sweep::load`].
    pub fn parse(text: &str, file: &Path) -> Result<Self, SweepError> {
        let fail = |place: String, message: String| SweepError::File {
            file: file.to_path_buf(),
            place,
            message,
        };
        let spec: SweepFileSpec = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map_or((0, 0), |span| line_column(text, span.start));
            fail(format!("{line}:{column}"), e.message().trim().to_owned())
        })?;
        let top = |key: &str, message: String| fail(key.to_owned(), message);
        let fixed = spec
            .set
            .iter()
            .map(|a| Override::parse(a).map_err(|e| top("set", e.to_string())))
            .collect::<Result<Vec<_>, _>>()?;
        let scenario_path = file
            .parent()
            .unwrap_or_else(|| Path::new(""))
            .join(&spec.scenario);
        let base = scenario::load_with(&scenario_path, &fixed)
            .map_err(|e| top("scenario", e.to_string()))?;
        let mut variations = Vec::with_capacity(spec.vary.len());
        for (n, vary) in spec.vary.into_iter().enumerate() {
            let values = match (vary.grid, vary.uniform, vary.normal, vary.choice) {
                (Some(grid), None, None, None) => Values::Grid(grid),
                (None, Some([low, high]), None, None) => Values::Uniform { low, high },
                (None, None, Some([mean, std]), None) => Values::Normal { mean, std },
                (None, None, None, Some(choice)) => Values::Choice(choice),
                _ => {
                    return Err(fail(
                        format!("vary[{n}] ({})", vary.key),
                        "give exactly one of grid = [...], uniform = [low, high], normal = [mean, std], choice = [...]".into(),
                    ));
                }
            };
            variations.push(Variation {
                key: vary.key,
                values,
            });
        }
        let name = spec.name.unwrap_or_else(|| {
            file.file_stem()
                .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned())
        });
        let mut sweep = Self::new(name, base, spec.seed, spec.draws, variations).map_err(|e| {
            let place = match &e {
                BuildError::Draws => "draws".to_owned(),
                BuildError::Variation { index, key, .. } => format!("vary[{index}] ({key})"),
                BuildError::TooManyRuns(_) => "vary".to_owned(),
                BuildError::Duplicate { second, key, .. } => format!("vary[{second}] ({key})"),
            };
            let message = match e {
                BuildError::Variation { error, .. } => error.to_string(),
                other => other.to_string(),
            };
            fail(place, message)
        })?;
        sweep.file = file.to_path_buf();
        Ok(sweep)
    }

    /// A checked sweep of `base` without a file (the Python front end's): `draws` per grid
    /// point, the variations in column order. `file` is the base scenario's file.
    ///
    /// # Errors
    /// `draws` is 0, a variation is unusable ([`Variation::check`]), or the sweep has more than
    /// [`MAX_RUNS`] runs.
    pub fn new(
        name: String,
        base: Scenario,
        seed: u64,
        draws: u64,
        variations: Vec<Variation>,
    ) -> Result<Self, BuildError> {
        if draws == 0 {
            return Err(BuildError::Draws);
        }
        for (second, variation) in variations.iter().enumerate() {
            if let Some(first) = variations
                .iter()
                .take(second)
                .position(|v| same_key(&v.key, &variation.key))
            {
                return Err(BuildError::Duplicate {
                    key: variation.key.clone(),
                    first,
                    second,
                });
            }
        }
        let mut runs = draws;
        for (index, variation) in variations.iter().enumerate() {
            variation
                .check(&base)
                .map_err(|error| BuildError::Variation {
                    index,
                    key: variation.key.clone(),
                    error: Box::new(error),
                })?;
            if let Values::Grid(v) = &variation.values {
                runs = runs.saturating_mul(v.len() as u64);
            }
        }
        if runs > MAX_RUNS {
            return Err(BuildError::TooManyRuns(runs));
        }
        Ok(Self {
            file: base.file.clone(),
            name,
            base,
            seed,
            draws,
            variations,
        })
    }

    /// The sweep's id, `<16 hex digits>/<runs>`: FNV-1a of the base scenario's effective
    /// contents (its typed tables after defaults and overrides, however the overrides were
    /// spelled), the seed, the draws and every variation (key and values), then the number of
    /// runs. Every row of
    /// its CSV carries it ([`crate::SWEEP_COLUMN`]), so `merge` can tell the shards of one sweep
    /// from those of another with the same columns, and knows how many runs make it whole.
    #[must_use]
    pub fn id(&self) -> String {
        let mut hash = dfmav_link::Fnv1a::new();
        hash.bytes(
            serde_json::to_string(&self.base.spec)
                .unwrap_or_default()
                .as_bytes(),
        );
        hash.bytes(&self.seed.to_le_bytes());
        hash.bytes(&self.draws.to_le_bytes());
        for variation in &self.variations {
            hash.bytes(b"\n");
            hash.bytes(variation.key.as_bytes());
            hash.bytes(format!("={:?}", variation.values).as_bytes());
        }
        format!("{:016x}/{}", hash.finish(), self.len())
    }

    /// The number of runs: the product of the grid sizes times `draws`.
    #[must_use]
    pub fn len(&self) -> u64 {
        self.variations
            .iter()
            .filter_map(|v| match &v.values {
                Values::Grid(values) => Some(values.len() as u64),
                _ => None,
            })
            .product::<u64>()
            * self.draws
    }

    /// `true` for a sweep without runs (never, once parsed: kept for the `len` convention).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values of run `index`: grid point `index / draws` (the first grid variation varies
    /// slowest), draw `index % draws`. The draws and the seed depend only on the sweep's seed and
    /// the draw number, so every grid point sees the same draws (common random numbers: two
    /// plans compared on one sweep face the same walls, drags and winds).
    #[must_use]
    pub fn point(&self, index: u64) -> RunPoint {
        let draw = index % self.draws;
        let mut grid_index = index / self.draws;
        let seed = mix(self.seed, draw);
        let mut rng = Rng::new(seed ^ 0x5EED_D4A7_0000_0001);
        let mut values = vec![toml::Value::Boolean(false); self.variations.len()];
        // Grid coordinates: the last grid variation varies fastest.
        for (slot, variation) in values.iter_mut().zip(&self.variations).rev() {
            if let Values::Grid(grid) = &variation.values {
                let n = grid.len() as u64;
                *slot = grid[(grid_index % n) as usize].clone();
                grid_index /= n;
            }
        }
        // Draws in file order, one stream per run.
        for (slot, variation) in values.iter_mut().zip(&self.variations) {
            match &variation.values {
                Values::Grid(_) => {}
                Values::Uniform { low, high } => {
                    *slot = (low + (high - low) * (1.0 - rng.unit())).into();
                }
                Values::Normal { mean, std } => *slot = (mean + std * rng.normal()).into(),
                Values::Choice(choice) => {
                    let n = choice.len() as u64;
                    *slot = choice[(rng.next_u64() % n) as usize].clone();
                }
            }
        }
        RunPoint {
            index,
            seed,
            values,
        }
    }

    /// The scenario of a run: the base, then `run.seed = seed`, then the variations.
    ///
    /// # Errors
    /// A drawn value the scenario refuses (a normal draw far in a tail, say).
    pub fn scenario(&self, point: &RunPoint) -> Result<Scenario, String> {
        let mut overrides = Vec::with_capacity(point.values.len() + 1);
        let seed = i64::try_from(point.seed).unwrap_or(i64::MAX);
        overrides.push(Override::new("run.seed", seed.into()).map_err(|e| e.to_string())?);
        for (variation, value) in self.variations.iter().zip(&point.values) {
            overrides
                .push(Override::new(&variation.key, value.clone()).map_err(|e| e.to_string())?);
        }
        self.base
            .with_overrides(&overrides)
            .map_err(|e| e.to_string())
    }
}

fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Whether two dotted keys name the same key (`plan.phase[1].law` and `plan.phase[1].law` with
/// other spacing, say): compared after parsing, so two spellings of one key are caught.
fn same_key(a: &str, b: &str) -> bool {
    match (
        Override::new(a, toml::Value::Boolean(true)),
        Override::new(b, toml::Value::Boolean(true)),
    ) {
        (Ok(a), Ok(b)) => a.path == b.path,
        _ => a == b,
    }
}
