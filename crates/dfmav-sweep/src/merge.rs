//! `dfmav sweep merge`: the CSVs of the shards of one sweep, joined in run order.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use super::engine::SWEEP_COLUMN;
use super::error::SweepError;

/// Reads the shards' CSVs and writes one CSV, rows in run order: the same bytes as the
/// unsharded sweep.
///
/// Every row must carry the same sweep id (its last column, [`crate::SWEEP_COLUMN`]): shards of
/// two sweeps with the same columns are refused. Every run number must be below the sweep's
/// number of runs, no run may appear twice, and every run must be there: a missing shard, or
/// one cut short (a killed or interrupted one), is refused with the runs it lacks.
///
/// # Errors
/// A file that cannot be read or is not a results CSV, headers or sweeps that differ, a run
/// out of range, twice or missing; writing fails.
pub fn merge<W: Write>(inputs: &[&Path], out: W, name: &Path) -> Result<u64, SweepError> {
    let mut header: Option<(csv::StringRecord, &Path)> = None;
    let mut sweep: Option<(String, u64, &Path)> = None;
    let mut rows: BTreeMap<u64, (csv::StringRecord, &Path)> = BTreeMap::new();
    for &input in inputs {
        let fail = |message: String| SweepError::Merge {
            file: input.to_path_buf(),
            message,
        };
        let mut reader = csv::Reader::from_path(input).map_err(|e| fail(e.to_string()))?;
        let this = reader.headers().map_err(|e| fail(e.to_string()))?.clone();
        if this.get(0) != Some("run") || this.get(1) != Some("seed") {
            return Err(fail(
                "not a sweep results CSV (its first columns are not run, seed)".into(),
            ));
        }
        if this.iter().next_back() != Some(SWEEP_COLUMN) {
            return Err(fail(format!(
                "its last column is not `{SWEEP_COLUMN}` (written by an older dfmav, or edited): merge shards written by this version"
            )));
        }
        match &header {
            Some((first, file)) if *first != this => {
                return Err(fail(format!(
                    "its header differs from that of {}: not shards of one sweep",
                    file.display()
                )));
            }
            Some(_) => {}
            None => header = Some((this.clone(), input)),
        }
        for (line, record) in reader.records().enumerate() {
            let record = record.map_err(|e| fail(e.to_string()))?;
            let row = line + 1;
            let run: u64 = record
                .get(0)
                .and_then(|r| r.parse().ok())
                .ok_or_else(|| fail(format!("row {row}: the run number is not a whole number")))?;
            let id = record.get(this.len() - 1).unwrap_or_default();
            let runs = match &sweep {
                Some((first, runs, file)) if first != id => {
                    return Err(fail(format!(
                        "row {row}: sweep {id}, but {} holds sweep {first}: shards of different sweeps",
                        file.display()
                    )));
                }
                Some((_, runs, _)) => *runs,
                None => {
                    let runs = id
                        .split_once('/')
                        .and_then(|(hash, runs)| {
                            (hash.len() == 16 && hash.bytes().all(|b| b.is_ascii_hexdigit()))
                                .then(|| runs.parse::<u64>().ok())
                                .flatten()
                        })
                        .ok_or_else(|| {
                            fail(format!("row {row}: `{id}` is not a sweep id (HASH/RUNS)"))
                        })?;
                    sweep = Some((id.to_owned(), runs, input));
                    runs
                }
            };
            if run >= runs {
                return Err(fail(format!(
                    "row {row}: run {run}, but the sweep has {runs} runs (0 to {})",
                    runs.saturating_sub(1)
                )));
            }
            if let Some((_, other)) = rows.get(&run) {
                return Err(fail(format!(
                    "run {run} is also in {}: the shards overlap",
                    other.display()
                )));
            }
            rows.insert(run, (record, input));
        }
    }
    let (Some((header, _)), Some((id, runs, _))) = (header, sweep) else {
        return Err(SweepError::Merge {
            file: name.to_path_buf(),
            message: "no rows to merge".into(),
        });
    };
    if rows.len() as u64 != runs {
        let missing: Vec<String> = (0..runs)
            .filter(|run| !rows.contains_key(run))
            .take(8)
            .map(|run| run.to_string())
            .collect();
        return Err(SweepError::Merge {
            file: name.to_path_buf(),
            message: format!(
                "sweep {id} has {runs} runs, the inputs {}: runs {}{} are missing (a shard is missing, or was cut short)",
                rows.len(),
                missing.join(", "),
                if runs - rows.len() as u64 > 8 {
                    ", ..."
                } else {
                    ""
                }
            ),
        });
    }
    let write_error = |e: csv::Error| SweepError::Write {
        file: name.to_path_buf(),
        message: e.to_string(),
    };
    let mut writer = csv::Writer::from_writer(out);
    writer.write_record(&header).map_err(write_error)?;
    for (record, _) in rows.values() {
        writer.write_record(record).map_err(write_error)?;
    }
    writer.flush().map_err(|e| SweepError::Write {
        file: name.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(rows.len() as u64)
}
