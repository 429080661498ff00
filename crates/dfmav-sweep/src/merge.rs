//! `dfmav sweep merge`: the CSVs of the shards of one sweep, joined in run order.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use super::error::SweepError;

/// Reads the shards' CSVs (same header, disjoint `run` numbers) and writes one CSV, rows in
/// run order: the same bytes as the unsharded sweep.
///
/// # Errors
/// A file that cannot be read or is not a results CSV, headers that differ, a run that appears
/// twice; writing fails.
pub fn merge<W: Write>(inputs: &[&Path], out: W, name: &Path) -> Result<u64, SweepError> {
    let mut header: Option<(csv::StringRecord, &Path)> = None;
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
        match &header {
            Some((first, file)) if *first != this => {
                return Err(fail(format!(
                    "its header differs from that of {}: not shards of one sweep",
                    file.display()
                )));
            }
            Some(_) => {}
            None => header = Some((this, input)),
        }
        for (line, record) in reader.records().enumerate() {
            let record = record.map_err(|e| fail(e.to_string()))?;
            let run: u64 = record.get(0).and_then(|r| r.parse().ok()).ok_or_else(|| {
                fail(format!(
                    "row {}: the run number is not a whole number",
                    line + 1
                ))
            })?;
            if let Some((_, other)) = rows.get(&run) {
                return Err(fail(format!(
                    "run {run} is also in {}: the shards overlap",
                    other.display()
                )));
            }
            rows.insert(run, (record, input));
        }
    }
    let Some((header, _)) = header else {
        return Err(SweepError::Merge {
            file: name.to_path_buf(),
            message: "no input CSVs to merge".into(),
        });
    };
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
