//! `dfmav sweep merge`: the CSVs of the shards of one sweep, joined in run order.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use super::engine::SWEEP_COLUMN;
use super::error::SweepError;

/// Why a shard's header is not that of a results CSV this version writes.
fn check_header(header: &csv::StringRecord) -> Result<(), String> {
    if header.get(0) != Some("run") || header.get(1) != Some("seed") {
        return Err("not a sweep results CSV (its first columns are not run, seed)".into());
    }
    if header.iter().next_back() != Some(SWEEP_COLUMN) {
        return Err(format!(
            "its last column is not `{SWEEP_COLUMN}` (written by an older dfmav, or edited): merge shards written by this version"
        ));
    }
    Ok(())
}

/// The run count of a sweep id `HASH/RUNS` (16 hex digits, a slash, a whole number).
fn runs_of(id: &str) -> Option<u64> {
    let (hash, runs) = id.split_once('/')?;
    (hash.len() == 16 && hash.bytes().all(|b| b.is_ascii_hexdigit()))
        .then(|| runs.parse::<u64>().ok())
        .flatten()
}

/// Why `kept` rows (those `has` finds) are not every run of sweep `id`, naming the first
/// missing runs.
fn check_complete(
    id: &str,
    runs: u64,
    has: impl Fn(u64) -> bool,
    kept: usize,
) -> Result<(), String> {
    if kept as u64 == runs {
        return Ok(());
    }
    let missing: Vec<String> = (0..runs)
        .filter(|run| !has(*run))
        .take(8)
        .map(|run| run.to_string())
        .collect();
    Err(format!(
        "sweep {id} has {runs} runs, the inputs {kept}: runs {}{} are missing (a shard is missing, or was cut short)",
        missing.join(", "),
        if runs - kept as u64 > 8 { ", ..." } else { "" }
    ))
}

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
        check_header(&this).map_err(fail)?;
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
                    let runs = runs_of(id).ok_or_else(|| {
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
    check_complete(&id, runs, |run| rows.contains_key(&run), rows.len()).map_err(|message| {
        SweepError::Merge {
            file: name.to_path_buf(),
            message,
        }
    })?;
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
