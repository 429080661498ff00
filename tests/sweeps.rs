//! Sweeps: determinism across job counts and shards, the CSV schema of `docs/sweeps.md`, failing
//! runs recorded as rows, interruption, and the docking envelope against SPEC 5.2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use dfmav_sweep::{self as sweep, OUTCOME_COLUMNS, Shard, Sweep, SweepError, SweepOptions};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Writes a sweep file into `dir` whose scenario is a file of the repository.
fn sweep_file(dir: &Path, name: &str, scenario: &str, body: &str) -> PathBuf {
    let path = dir.join(name);
    let scenario = root().join("scenarios").join(scenario);
    let text = format!("scenario = {:?}\n{body}", scenario.display().to_string());
    std::fs::write(&path, text).unwrap();
    path
}

/// The CSV and the report, with every row kept; the rates counted as the rows were written are
/// those of the kept rows.
fn run_to_bytes(sweep: &Sweep, options: SweepOptions) -> (Vec<u8>, sweep::SweepReport) {
    let mut out = Vec::new();
    let options = SweepOptions {
        keep_rows: true,
        ..options
    };
    let report = sweep::run_sweep(sweep, options, &mut out, "mem.csv".as_ref()).unwrap();
    assert_eq!(
        report.rates,
        sweep::rates(sweep, &report.rows, sweep::RATE_VALUES)
    );
    (out, report)
}

fn dfmav(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

/// A small random sweep: short envelope approaches with noisy sensors, drawn walls and winds.
const NOISY: &str = r#"
seed = 7
draws = 5
set = ["run.duration=9.0", "wind.turbulence_time=0.3"]
[[vary]]
key = "plan.phase[1].law.until_rate"
grid = [0.3, 0.45]
[[vary]]
key = "vehicle.wall_position"
uniform = [4.95, 5.05]
[[vary]]
key = "wind.turbulence"
uniform = [0.0, 0.1]
[[vary]]
key = "sensors.noise.x"
normal = [0.002, 0.0005]
[[vary]]
key = "run.rebound"
choice = ["paper", "translational"]
"#;

#[test]
fn same_csv_whatever_the_job_count_and_shards_merge_to_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = sweep_file(dir.path(), "noisy.toml", "envelope_approach.toml", NOISY);
    let sweep = Sweep::load(&file).unwrap();
    assert_eq!(sweep.len(), 10);
    let jobs = |jobs| SweepOptions {
        jobs,
        ..SweepOptions::default()
    };
    let (one, report) = run_to_bytes(&sweep, jobs(1));
    assert_eq!(report.finished, 10);
    for n in [2, 3] {
        assert_eq!(run_to_bytes(&sweep, jobs(n)).0, one, "{n} jobs");
    }
    // The draws really vary, and each run's seed is its run.seed.
    let text = String::from_utf8(one.clone()).unwrap();
    let walls: std::collections::BTreeSet<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap())
        .collect();
    assert_eq!(
        walls.len(),
        5,
        "five draws, shared by both grid points:\n{text}"
    );
    let point = sweep.point(3);
    assert_eq!(sweep.scenario(&point).unwrap().spec.run.seed, point.seed);
    // Shards through the CLI, merged: the unsharded CSV byte for byte.
    let path = file.to_str().unwrap();
    let whole = dfmav(&["sweep", path, "-j", "2", "-o", "whole.csv"], dir.path());
    assert!(
        whole.status.success(),
        "{}",
        String::from_utf8_lossy(&whole.stderr)
    );
    assert_eq!(std::fs::read(dir.path().join("whole.csv")).unwrap(), one);
    let mut parts = Vec::new();
    for k in 1..=3 {
        let name = format!("part{k}.csv");
        let shard = format!("{k}/3");
        let out = dfmav(&["sweep", path, "--shard", &shard, "-o", &name], dir.path());
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        parts.push(name);
    }
    let mut args = vec!["sweep", "merge"];
    args.extend(parts.iter().rev().map(String::as_str));
    args.extend(["-o", "merged.csv"]);
    let merged = dfmav(&args, dir.path());
    assert!(
        merged.status.success(),
        "{}",
        String::from_utf8_lossy(&merged.stderr)
    );
    assert_eq!(std::fs::read(dir.path().join("merged.csv")).unwrap(), one);
    // Overlapping shards and an existing output are refused, and nothing is overwritten.
    let overlap = dfmav(
        &["sweep", "merge", "part1.csv", "part1.csv", "-o", "x.csv"],
        dir.path(),
    );
    assert_eq!(overlap.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&overlap.stderr).contains("the shards overlap"));
    let again = dfmav(&["sweep", path, "-o", "whole.csv"], dir.path());
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("already exists"));
    let over_input = dfmav(&["sweep", path, "-o", path, "--force"], dir.path());
    assert_eq!(over_input.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&over_input.stderr).contains("is the input file"));
    assert!(
        std::fs::read_to_string(&file)
            .unwrap()
            .contains("draws = 5")
    );
}

#[test]
fn the_csv_header_is_the_documented_schema() {
    let docs = std::fs::read_to_string(root().join("docs/sweeps.md")).unwrap();
    let section = docs.split("## The results CSV").nth(1).unwrap();
    let section = section.split("\n## ").next().unwrap();
    let documented: Vec<&str> = section
        .lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split('`').next())
        .collect();
    let mut expected = vec!["run", "seed"];
    expected.extend(OUTCOME_COLUMNS);
    expected.push(sweep::SWEEP_COLUMN);
    assert_eq!(
        documented, expected,
        "docs/sweeps.md and OUTCOME_COLUMNS differ"
    );
    let dir = tempfile::tempdir().unwrap();
    let file = sweep_file(dir.path(), "s.toml", "envelope_approach.toml", NOISY);
    let sweep = Sweep::load(&file).unwrap();
    let header = sweep::header(&sweep);
    let keys: Vec<&str> = sweep.variations.iter().map(|v| v.key.as_str()).collect();
    assert_eq!(&header[2..2 + keys.len()], keys.as_slice());
    let (bytes, _) = run_to_bytes(&sweep, SweepOptions::default());
    let mut reader = csv::Reader::from_reader(bytes.as_slice());
    assert_eq!(reader.headers().unwrap().iter().collect::<Vec<_>>(), header);
    let column = |name: &str| header.iter().position(|h| h == name).unwrap();
    for (n, record) in reader.records().enumerate() {
        let record = record.unwrap();
        assert_eq!(record.len(), header.len());
        assert_eq!(record[0].parse::<usize>().unwrap(), n);
        assert!(["ok", "failed", "invalid", "error"].contains(&&record[column("status")]));
        assert!(["true", "false"].contains(&&record[column("docked_first_contact")]));
        assert!(
            ["inelastic", "elastic", "rest", "none"].contains(&&record[column("first_contact")])
        );
        assert!(["true", "false"].contains(&&record[column("released")]));
        for name in ["impacts", "rebounds", "rests"] {
            record[column(name)].parse::<u64>().unwrap();
        }
        for name in [
            "max_error_x",
            "max_error_z",
            "max_error_theta",
            "max_error_beta",
            "max_step_theta_ref",
            "end_time",
        ] {
            assert!(record[column(name)].parse::<f64>().unwrap().is_finite());
        }
        let ratio = &record[column("min_fx_over_speed")];
        assert_eq!(ratio.is_empty(), record[column("impacts")] == *"0");
    }
}

#[test]
fn a_faulting_run_and_an_invalid_draw_are_rows() {
    let dir = tempfile::tempdir().unwrap();
    // The second grid value trips the speed limit: a controller fault. A normal draw of the
    // mass with a large deviation (one deviation either side is still a valid mass, as the
    // sweep's check asks) lands below zero in some runs: invalid scenarios.
    let body = r#"
seed = 3
draws = 4
set = ["run.duration=9.0"]
[[vary]]
key = "controller.limits.speed"
grid = [50.0, 0.05]
[[vary]]
key = "vehicle.mass"
normal = [1.5, 1.0]
"#;
    let file = sweep_file(dir.path(), "f.toml", "envelope_approach.toml", body);
    let sweep = Sweep::load(&file).unwrap();
    let (bytes, report) = run_to_bytes(&sweep, SweepOptions::default());
    assert_eq!(report.finished, 8);
    let text = String::from_utf8(bytes).unwrap();
    let statuses: Vec<_> = report.rows.iter().map(|r| r.outcome.status).collect();
    assert!(statuses.contains(&sweep::Status::Invalid), "{text}");
    assert!(statuses.contains(&sweep::Status::Failed), "{text}");
    for row in &report.rows {
        let mass = row.point.values[1].as_float().unwrap();
        let limited = row.point.values[0].as_float().unwrap() < 1.0;
        match row.outcome.status {
            sweep::Status::Invalid => {
                assert!(mass < 0.5, "{mass}");
                assert!(
                    row.outcome.error.contains("vehicle.mass"),
                    "{}",
                    row.outcome.error
                );
            }
            sweep::Status::Failed => {
                let summary = row.outcome.summary.as_ref().unwrap();
                assert!(
                    !summary.faults.is_empty() || summary.termination.name() != "mission_complete"
                );
                if limited {
                    assert!(
                        summary
                            .faults
                            .iter()
                            .any(|f| f.kind == "invalid_measurement")
                    );
                }
            }
            sweep::Status::Ok => assert!(!limited && mass > 0.0, "{mass}"),
            status => panic!(
                "run {}: {status:?} ({mass}, limited {limited})",
                row.point.index
            ),
        }
    }
    assert!(
        text.lines()
            .any(|l| l.contains(",failed,") && l.contains("invalid_measurement")),
        "{text}"
    );
    assert!(
        text.lines()
            .any(|l| l.contains(",invalid,") && l.contains("vehicle.mass")),
        "{text}"
    );
}

#[test]
fn bad_sweep_files_name_the_problem_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let check = |body: &str, expect: &str| {
        let file = sweep_file(dir.path(), "bad.toml", "envelope_approach.toml", body);
        let message = Sweep::load(&file).unwrap_err().to_string();
        assert!(
            message.contains("bad.toml") && message.contains(expect),
            "{message}"
        );
    };
    check(
        "[[vary]]\nkey = \"vehicle.wall_positon\"\ngrid = [5.0]\n",
        "vary[0] (vehicle.wall_positon)",
    );
    check(
        "[[vary]]\nkey = \"vehicle.mass\"\ngrid = [1.0, -1.0]\n",
        "vary[0] (vehicle.mass)",
    );
    check(
        "[[vary]]\nkey = \"vehicle.mass\"\nuniform = [1.0, 2.0]\ngrid = [1.0]\n",
        "exactly one of",
    );
    check(
        "[[vary]]\nkey = \"vehicle.mass\"\nuniform = [2.0, 1.0]\n",
        "low <= high",
    );
    check("draw = 3\n", "2:1");
    check("draws = 0\n", "draws");
    assert!(matches!(Shard::parse("0/3"), Err(SweepError::Shard(_))));
    assert!(matches!(Shard::parse("3"), Err(SweepError::Shard(_))));
}

#[test]
fn an_interrupted_sweep_keeps_its_finished_rows_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let file = sweep_file(dir.path(), "i.toml", "envelope_approach.toml", NOISY);
    let sweep = Sweep::load(&file).unwrap();
    let (full, _) = run_to_bytes(&sweep, SweepOptions::default());
    let stop = Arc::new(AtomicUsize::new(0));
    let flag = Arc::clone(&stop);
    let options = SweepOptions {
        jobs: 1,
        stop: Some(Arc::clone(&stop)),
        progress: Some(Box::new(move |done, _| {
            if done == 3 {
                flag.store(2, Ordering::Relaxed);
            }
        })),
        ..SweepOptions::default()
    };
    let (bytes, report) = run_to_bytes(&sweep, options);
    assert!(report.interrupted);
    assert!(
        report.finished >= 3 && report.finished < 10,
        "{}",
        report.finished
    );
    // The kept rows are the first rows of the full sweep, byte for byte.
    let full = String::from_utf8(full).unwrap();
    let kept = String::from_utf8(bytes).unwrap();
    assert!(
        full.starts_with(&kept),
        "{kept}\nis not a prefix of\n{full}"
    );
    assert_eq!(kept.lines().count() as u64, report.finished + 1);
}

/// The partial file a running `dfmav sweep -o NAME` writes into `dir`.
fn partial_of(dir: &Path, name: &str) -> Option<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&format!(".{name}.partial")))
        })
}

#[test]
fn ctrl_c_stops_the_sweep_binary_which_keeps_a_prefix_of_its_rows() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    // Far more runs than finish before the signal: only draws, so that run i's values and seed
    // depend on the sweep's seed and i alone, and a shorter sweep has the same first rows.
    let body = |draws: u32| {
        format!(
            "seed = 11\ndraws = {draws}\nset = [\"run.duration=9.0\"]\n[[vary]]\nkey = \"vehicle.wall_position\"\nuniform = [4.95, 5.05]\n"
        )
    };
    sweep_file(
        dir.path(),
        "long.toml",
        "envelope_approach.toml",
        &body(5000),
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(["sweep", "long.toml", "-j", "2", "-o", "r.csv", "-q"])
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    // The first rows reach the partial file (written in run order, through a buffer).
    loop {
        let rows = partial_of(dir.path(), "r.csv")
            .and_then(|p| std::fs::read_to_string(p).ok())
            .map_or(0, |t| t.lines().count());
        if rows >= 3 {
            break;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the sweep ended ({status}) before it could be interrupted");
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("no rows after 120 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("the sweep did not stop within 120 s of its start");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("sweep interrupted by SIGINT"), "{stderr}");
    // Committed under its name; nothing partial left.
    assert!(partial_of(dir.path(), "r.csv").is_none());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "long.toml" && n != "r.csv")
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let kept = std::fs::read_to_string(dir.path().join("r.csv")).unwrap();
    let rows = kept.lines().count() - 1;
    assert!(kept.ends_with('\n'), "the last row is complete");
    assert!((2..5000).contains(&rows), "{rows} rows");
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(
        summary.contains(&format!("{rows} of 5000 runs")),
        "{summary}"
    );
    // The uninterrupted sweep's first rows, byte for byte (a few more runs than were kept).
    let short = sweep_file(
        dir.path(),
        "short.toml",
        "envelope_approach.toml",
        &body(u32::try_from(rows).unwrap() + 3),
    );
    let (full, _) = run_to_bytes(&Sweep::load(&short).unwrap(), SweepOptions::default());
    let full = String::from_utf8(full).unwrap();
    // Every cell but the last, the sweep id (the shorter sweep is another sweep).
    let cells = |text: &str| -> Vec<String> {
        text.lines()
            .map(|l| l.rsplit_once(',').map_or(l, |(cells, _)| cells).to_owned())
            .collect()
    };
    assert!(
        cells(&full).starts_with(&cells(&kept)),
        "{kept}\nis not a prefix of\n{full}"
    );
}

#[test]
fn the_envelope_boundary_is_within_one_grid_cell_of_spec_5_2() {
    // A coarse grid of the shipped envelope sweep.
    let dir = tempfile::tempdir().unwrap();
    let body = r#"
[[vary]]
key = "plan.phase[1].law.until_rate"
grid = [0.2, 0.3, 0.4, 0.5]
[[vary]]
key = "plan.phase[2].law.accel"
grid = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
"#;
    let file = sweep_file(dir.path(), "e.toml", "envelope_approach.toml", body);
    let sweep = Sweep::load(&file).unwrap();
    let params = sweep.base.config.truth;
    let threshold = dfmav_model::inelastic_threshold(&params).unwrap();
    assert!((threshold - 2.2547).abs() < 1e-4);
    let cell = 0.1;
    let (_, report) = run_to_bytes(&sweep, SweepOptions::default());
    for speed in [0.2, 0.3, 0.4, 0.5] {
        // F_X = M a + lambda_x v at contact speed v: inelastic above this push acceleration.
        let predicted = (threshold - params.ram_drag) * speed / params.mass;
        let column: Vec<_> = report
            .rows
            .iter()
            .filter(|r| r.point.values[0].as_float() == Some(speed))
            .map(|r| {
                (
                    r.point.values[1].as_float().unwrap(),
                    r.outcome.docked_first_contact(),
                )
            })
            .collect();
        assert_eq!(column.len(), 7);
        assert!(
            column.iter().any(|c| c.1) && column.iter().any(|c| !c.1),
            "{speed}: {column:?}"
        );
        for (accel, docked) in column {
            if accel <= predicted - cell {
                assert!(
                    !docked,
                    "v {speed}, a {accel}: docked, predicted elastic below {predicted}"
                );
            }
            if accel >= predicted + cell {
                assert!(
                    docked,
                    "v {speed}, a {accel}: rebounded, predicted inelastic above {predicted}"
                );
            }
        }
    }
}

#[test]
fn a_sweep_built_without_a_file_runs_as_its_file_does() {
    use dfmav_scenario::{self as scenario, Override};
    use sweep::{BuildError, Cell, CellKind, OUTCOME_KINDS, Values, Variation, VariationError};

    let dir = tempfile::tempdir().unwrap();
    let file = sweep_file(dir.path(), "n.toml", "envelope_approach.toml", NOISY);
    let from_file = Sweep::load(&file).unwrap();
    let fixed: Vec<Override> = ["run.duration=9.0", "wind.turbulence_time=0.3"]
        .iter()
        .map(|a| Override::parse(a).unwrap())
        .collect();
    let base =
        scenario::load_with(&root().join("scenarios/envelope_approach.toml"), &fixed).unwrap();
    let built = Sweep::new(
        "n".into(),
        base.clone(),
        from_file.seed,
        from_file.draws,
        from_file.variations.clone(),
    )
    .unwrap();
    let (file_csv, file_report) = run_to_bytes(&from_file, SweepOptions::default());
    let (built_csv, _) = run_to_bytes(&built, SweepOptions::default());
    assert_eq!(file_csv, built_csv);
    // Every cell is of its column's kind, and its CSV text is the row's.
    for row in &file_report.rows {
        let cells = row.outcome.cells();
        assert_eq!(cells.len(), OUTCOME_KINDS.len());
        for (cell, kind) in cells.iter().zip(OUTCOME_KINDS) {
            let fits = match cell {
                Cell::Empty => true,
                Cell::Flag(_) => kind == CellKind::Flag,
                Cell::Count(_) => kind == CellKind::Count,
                Cell::Number(_) => kind == CellKind::Number,
                Cell::Text(_) => kind == CellKind::Text,
            };
            assert!(fits, "{cell:?} in a {kind:?} column");
        }
        let text: Vec<String> = cells.iter().map(Cell::csv).collect();
        assert_eq!(text, row.outcome.columns());
    }
    // The checks of the file's variations, without the file.
    let vary = |key: &str, values: Values| Variation {
        key: key.into(),
        values,
    };
    let build = |variations: Vec<Variation>, draws: u64| {
        Sweep::new("n".into(), base.clone(), 0, draws, variations)
    };
    assert!(matches!(build(vec![], 0), Err(BuildError::Draws)));
    let unknown = build(
        vec![vary("vehicle.masss", Values::Grid(vec![1.0.into()]))],
        1,
    );
    match unknown {
        Err(BuildError::Variation {
            index: 0,
            key,
            error,
        }) => {
            assert_eq!(key, "vehicle.masss");
            assert!(
                matches!(*error, VariationError::Scenario(ref e) if e.key == "vehicle.masss"),
                "{error}"
            );
        }
        other => panic!("{other:?}"),
    }
    let reversed = Values::Uniform {
        low: 2.0,
        high: 1.0,
    };
    let empty = build(
        vec![
            vary("vehicle.mass", Values::Grid(vec![1.0.into()])),
            vary("vehicle.wall_position", Values::Choice(vec![])),
        ],
        1,
    );
    assert!(
        matches!(&empty, Err(BuildError::Variation { index: 1, error, .. }) if matches!(**error, VariationError::Values(_))),
        "{empty:?}"
    );
    assert!(matches!(
        build(vec![vary("vehicle.mass", reversed)], 1),
        Err(BuildError::Variation { .. })
    ));
    assert!(matches!(
        build(vec![vary("vehicle..mass", Values::Grid(vec![1.0.into()]))], 1),
        Err(BuildError::Variation { error, .. }) if matches!(*error, VariationError::Key(_))
    ));
    let wide = Values::Grid(
        (0..4000)
            .map(|i| (5.0 + f64::from(i) * 1e-6).into())
            .collect(),
    );
    assert!(matches!(
        build(vec![vary("vehicle.wall_position", wide)], 3000),
        Err(BuildError::TooManyRuns(12_000_000))
    ));
}

/// A writer that takes `room` bytes, then fails as a full disk does.
struct Full {
    room: usize,
}

impl std::io::Write for Full {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        if self.room == 0 {
            return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
        }
        let n = data.len().min(self.room);
        self.room -= n;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn the_first_failed_write_stops_the_sweep() {
    // Issue 18, item 15: a full disk was noticed only at the end, after every run.
    let dir = tempfile::tempdir().unwrap();
    let body = "draws = 400\nset = [\"run.duration=0.3\"]\n[[vary]]\nkey = \"vehicle.wall_position\"\nuniform = [4.9, 5.1]\n";
    let file = sweep_file(dir.path(), "s.toml", "hover.toml", body);
    let sweep = Sweep::load(&file).unwrap();
    let started = Arc::new(AtomicUsize::new(0));
    let counter = Arc::clone(&started);
    let options = SweepOptions {
        jobs: 2,
        progress: Some(Box::new(move |done, _| {
            counter.store(usize::try_from(done).unwrap(), Ordering::Relaxed);
        })),
        ..SweepOptions::default()
    };
    // Room for the header and a few rows.
    let error =
        sweep::run_sweep(&sweep, options, Full { room: 4000 }, "full.csv".as_ref()).unwrap_err();
    assert!(matches!(error, SweepError::Write { .. }), "{error}");
    let runs = started.load(Ordering::Relaxed);
    assert!(runs < 100, "{runs} of 400 runs ran after the disk was full");
}

#[test]
fn jobs_are_capped_a_key_varied_twice_and_a_spread_out_of_range_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let one = "draws = 1\n[[vary]]\nkey = \"vehicle.wall_position\"\ngrid = [5.0]\n";
    let sweep = Sweep::load(&sweep_file(dir.path(), "one.toml", "hover.toml", one)).unwrap();
    let jobs = sweep::max_jobs() + 1;
    let error = sweep::run_sweep(
        &sweep,
        SweepOptions {
            jobs,
            ..SweepOptions::default()
        },
        std::io::sink(),
        "x.csv".as_ref(),
    )
    .unwrap_err();
    assert!(matches!(error, SweepError::Jobs { .. }), "{error}");
    assert!(error.to_string().contains(&format!("-j {jobs}")), "{error}");
    // The same key twice (issue 18, item 8), also spelled differently.
    let twice = "[[vary]]\nkey = \"vehicle.mass\"\ngrid = [1.0, 2.0]\n[[vary]]\nkey = \"vehicle.mass\"\ngrid = [3.0, 4.0]\n";
    let error = Sweep::load(&sweep_file(dir.path(), "twice.toml", "hover.toml", twice))
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("varied twice, by vary[0] and vary[1]"),
        "{error}"
    );
    // The spread is range-checked like the mean (issue 18, item 7).
    for (values, bad) in [
        ("normal = [5.0, 4e307]", "4e307"),
        ("uniform = [4.9, 1e300]", "1e300"),
    ] {
        let body = format!("[[vary]]\nkey = \"vehicle.wall_position\"\n{values}\n");
        let error = Sweep::load(&sweep_file(dir.path(), "spread.toml", "hover.toml", &body))
            .unwrap_err()
            .to_string();
        assert!(error.contains("vehicle.wall_position"), "{bad}: {error}");
    }
}

#[test]
fn csv_cells_a_spreadsheet_would_run_as_formulas_are_escaped() {
    // Issue 18, item 17.
    for (text, cell) in [
        ("=HYPERLINK(\"http://x\")", "'=HYPERLINK(\"http://x\")"),
        ("+1", "'+1"),
        ("-1", "'-1"),
        ("@SUM(A1)", "'@SUM(A1)"),
        ("paper", "paper"),
    ] {
        assert_eq!(sweep::cell(&toml::Value::String(text.into())), cell);
    }
    // Numbers stay numbers, negative ones too.
    assert_eq!(sweep::cell(&toml::Value::Float(-0.5)), "-0.5");
    assert_eq!(sweep::cell(&toml::Value::Integer(-3)), "-3");
}

#[test]
fn merge_refuses_other_sweeps_missing_or_cut_shards_and_runs_out_of_range() {
    // Issue 18, item 10: all four were merged with exit 0.
    let dir = tempfile::tempdir().unwrap();
    let body = |seed: u64| {
        format!(
            "seed = {seed}\nset = [\"run.duration=0.1\"]\n[[vary]]\nkey = \"vehicle.wall_position\"\ngrid = [4.9, 4.95, 5.0, 5.05, 5.1, 5.15]\n"
        )
    };
    let one = sweep_file(dir.path(), "one.toml", "hover.toml", &body(1));
    let other = sweep_file(dir.path(), "other.toml", "hover.toml", &body(2));
    let shard = |file: &Path, k: &str, out: &str| {
        let run = dfmav(
            &[
                "sweep",
                file.to_str().unwrap(),
                "-q",
                "--shard",
                k,
                "-o",
                out,
            ],
            dir.path(),
        );
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    };
    shard(&one, "1/3", "a1.csv");
    shard(&one, "2/3", "a2.csv");
    shard(&one, "3/3", "a3.csv");
    shard(&other, "3/3", "b3.csv");
    let merge = |inputs: &[&str]| {
        let mut args = vec!["sweep", "merge"];
        args.extend(inputs);
        args.extend(["-o", "merged.csv", "--force"]);
        dfmav(&args, dir.path())
    };
    let whole = merge(&["a1.csv", "a2.csv", "a3.csv"]);
    assert!(
        whole.status.success(),
        "{}",
        String::from_utf8_lossy(&whole.stderr)
    );
    let refused = |inputs: &[&str], why: &str| {
        let out = merge(inputs);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{inputs:?}: {stderr}");
        assert!(stderr.contains(why), "{inputs:?}: {stderr}");
    };
    refused(
        &["a1.csv", "a2.csv", "b3.csv"],
        "shards of different sweeps",
    );
    refused(&["a1.csv", "a2.csv"], "runs 2, 5 are missing");
    // A shard cut at a line boundary.
    let text = std::fs::read_to_string(dir.path().join("a3.csv")).unwrap();
    let cut: Vec<&str> = text.lines().take(2).collect();
    std::fs::write(dir.path().join("cut.csv"), cut.join("\n") + "\n").unwrap();
    refused(&["a1.csv", "a2.csv", "cut.csv"], "runs 5 are missing");
    // A forged row with an enormous run number.
    let mut lines: Vec<String> = text.lines().map(ToOwned::to_owned).collect();
    let forged = lines[1].replacen(
        lines[1].split(',').next().unwrap(),
        "18446744073709551615",
        1,
    );
    lines.push(forged);
    std::fs::write(dir.path().join("forged.csv"), lines.join("\n") + "\n").unwrap();
    refused(
        &["a1.csv", "a2.csv", "forged.csv"],
        "run 18446744073709551615, but the sweep has 6 runs",
    );
}

#[test]
fn a_sweep_whose_results_the_disk_does_not_take_exits_2_and_keeps_nothing() {
    // Issue 18: "the first failed write stops the sweep at once, with exit 2". A file size
    // limit of 0 (SIGXFSZ ignored: every write to a file fails with EFBIG) stands in for the
    // full disk.
    let dir = tempfile::tempdir().unwrap();
    let body = "draws = 50\nset = [\"run.duration=0.3\"]\n[[vary]]\nkey = \"vehicle.wall_position\"\nuniform = [4.9, 5.1]\n";
    let file = sweep_file(dir.path(), "s.toml", "hover.toml", body);
    let out = Command::new("bash")
        .arg("-c")
        .arg(r#"trap '' XFSZ; ulimit -f 0; exec "$0" "$@""#)
        .arg(env!("CARGO_BIN_EXE_dfmav"))
        .args(["sweep", "-q", "-j", "1", "-o", "results.csv"])
        .arg(&file)
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("File too large"), "{stderr}");
    let csv: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name.contains("results"))
        .collect();
    assert!(csv.is_empty(), "{csv:?}");
}

/// One run of the realistic sweep: its plan, status, termination, whether it docked at the first
/// contact and that contact's speed (m/s, NaN without a contact).
struct Realistic {
    plan: String,
    status: String,
    termination: String,
    docked_first: String,
    first_contact_speed: f64,
}

/// The first `draws` draws of `sweeps/realistic.toml`: per plan, the runs and how each ended.
fn realistic(draws: u64) -> Vec<Realistic> {
    realistic_of("realistic.toml", draws)
}

/// The first `draws` draws of a sweep of `sweeps/`.
fn realistic_of(name: &str, draws: u64) -> Vec<Realistic> {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sweeps")
        .join(name);
    let mut sweep = Sweep::load(&file).unwrap();
    sweep.draws = draws;
    let (bytes, report) = run_to_bytes(&sweep, SweepOptions::default());
    assert_eq!(report.finished, 2 * draws);
    let text = String::from_utf8(bytes).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let columns = [
        "plan.builtin",
        "status",
        "termination",
        "docked_first_contact",
        "first_contact_speed",
    ]
    .map(column);
    lines
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            let cell = |k: usize| cells[columns[k]].to_owned();
            Realistic {
                plan: cell(0),
                status: cell(1),
                termination: cell(2),
                docked_first: cell(3),
                first_contact_speed: cells[columns[4]].parse().unwrap_or(f64::NAN),
            }
        })
        .collect()
}

/// The share of `plan`'s runs that reached their goal.
fn success_rate(rows: &[Realistic], plan: &str) -> f64 {
    let runs: Vec<_> = rows.iter().filter(|r| r.plan == plan).collect();
    let ok = runs.iter().filter(|r| r.status == "ok").count();
    ok as f64 / runs.len() as f64
}

/// Every run that did not reach its goal names why; the robust design's contact-speed bound
/// (`max_contact_speed`, 0.47 m/s) holds in every draw, under the wind, the gust and the
/// turbulence (its wind allowance).
fn assert_named_outcomes_and_the_speed_bound(rows: &[Realistic]) {
    for r in rows {
        assert!(
            (r.status == "ok") == (r.termination == "mission_complete"),
            "{} {} {}",
            r.plan,
            r.status,
            r.termination
        );
        assert!(!r.termination.is_empty() && r.termination != "completed");
        if r.plan == "robust" {
            assert!(
                r.first_contact_speed <= 0.47,
                "contact at {} m/s",
                r.first_contact_speed
            );
        }
    }
}

#[test]
fn two_hundred_realistic_draws_meet_the_issues_targets_and_end_in_named_outcomes() {
    // Issue 19, section 5: the shipped sweep's first 200 draws (measured 99.5 % for `robust`,
    // 94.5 % for `paper`; the whole 1000, 99.8 % and 91.1 %, docs/robustness.md; before the
    // redock and the design over the intervals, 94.5 % and 25.0 %).
    let rows = realistic(200);
    let (robust, paper) = (success_rate(&rows, "robust"), success_rate(&rows, "paper"));
    assert!(robust >= 0.99, "robust {robust}");
    assert!(paper >= 0.9, "paper {paper}");
    assert_named_outcomes_and_the_speed_bound(&rows);
    // Docked at the first contact is reported for every run.
    for r in &rows {
        assert!(
            r.docked_first == "true" || r.docked_first == "false",
            "{}",
            r.docked_first
        );
    }
}

#[test]
fn two_hundred_draws_with_an_imu_and_late_fixes_meet_the_issues_targets() {
    // Issue 20, section 3: the realistic draws flown on the estimator, the fixes' latency drawn
    // in 0-20 ms and their rate in 50-200 Hz (measured on the first 200: robust 100 %, paper
    // 93.5 %; the whole 1000, 100 % and 92.2 %, docs/estimation.md).
    let rows = realistic_of("realistic_imu.toml", 200);
    let (robust, paper) = (success_rate(&rows, "robust"), success_rate(&rows, "paper"));
    assert!(robust >= 0.99, "robust {robust}");
    assert!(paper >= 0.9, "paper {paper}");
    assert_named_outcomes_and_the_speed_bound(&rows);
    // The estimator never diverged: no run ends in it.
    assert!(rows.iter().all(|r| r.termination != "estimator_diverged"));
}
