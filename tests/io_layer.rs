//! The CLI's input and output layer, tried as a hostile user would: outputs that would destroy
//! data are refused before anything runs, parallel runs keep every log, signals finish the log,
//! a killed run's log is recovered, long runs stay bounded, and every message names its key.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn dfmav(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the binary runs")
}

fn spawn(args: &[&str], dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn hover() -> String {
    common::repo("scenarios/hover.toml").display().to_string()
}

fn files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn no_partials(dir: &Path) {
    let partials: Vec<String> = files(dir)
        .into_iter()
        .filter(|n| n.contains(".partial"))
        .collect();
    assert!(partials.is_empty(), "left behind: {partials:?}");
}

/// Asserts exit 2 with `expect` in stderr, and that nothing was written to `dir`.
fn refused(args: &[&str], dir: &Path, expect: &str) {
    let before = files(dir);
    let output = dfmav(args, dir);
    assert_eq!(
        output.status.code(),
        Some(2),
        "{args:?}: {}",
        stderr(&output)
    );
    assert!(
        stderr(&output).contains(expect),
        "{args:?}: `{expect}` not in {}",
        stderr(&output)
    );
    assert_eq!(files(dir), before, "{args:?} wrote something");
}

#[test]
fn outputs_that_would_destroy_data_are_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = std::fs::read_to_string(hover()).unwrap();
    std::fs::write(d.join("s.toml"), &text).unwrap();
    refused(&["run", "s.toml", "-o", "s.toml"], d, "is the input file");
    std::os::unix::fs::symlink("s.toml", d.join("link.mcap")).unwrap();
    refused(
        &["run", "s.toml", "-o", "link.mcap"],
        d,
        "is the input file",
    );
    std::fs::hard_link(d.join("s.toml"), d.join("hard.mcap")).unwrap();
    refused(
        &["run", "s.toml", "-o", "hard.mcap"],
        d,
        "is the input file",
    );
    std::fs::create_dir(d.join("dir")).unwrap();
    refused(&["run", "s.toml", "-o", "dir"], d, "directory");
    refused(&["run", "s.toml", "-o", "new/"], d, "directory");
    refused(&["run", "s.toml", "-o", "."], d, "directory");
    refused(&["run", "s.toml", "-o", ".."], d, "directory");
    refused(
        &["run", "s.toml", "-o", "/dev/null"],
        d,
        "refusing to replace it",
    );
    refused(
        &["run", "s.toml", "--no-log", "--summary-json", "/dev/null"],
        d,
        "refusing to replace it",
    );
    std::fs::write(d.join("old.mcap"), b"a result").unwrap();
    refused(&["run", "s.toml", "-o", "old.mcap"], d, "--force");
    refused(
        &[
            "run",
            "s.toml",
            "-o",
            "x.mcap",
            "--summary-json",
            "./x.mcap",
        ],
        d,
        "same file",
    );
    refused(
        &["run", "s.toml", "-o", "x.mcap", "--summary-json", "s.toml"],
        d,
        "is the input file",
    );
    assert_eq!(std::fs::read(d.join("old.mcap")).unwrap(), b"a result");
    assert_eq!(std::fs::read_to_string(d.join("s.toml")).unwrap(), text);
    // /dev/null is still the device.
    use std::os::unix::fs::FileTypeExt as _;
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );

    // --force replaces an existing log (and only a regular file).
    let output = dfmav(&["run", "s.toml", "-o", "old.mcap", "--force"], d);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert!(
        std::fs::read(d.join("old.mcap"))
            .unwrap()
            .starts_with(b"\x89MCAP0\r\n")
    );
    refused(
        &["run", "s.toml", "-o", "/dev/null", "--force"],
        d,
        "refusing to replace it",
    );
    no_partials(d);
}

#[test]
fn parallel_failing_runs_keep_every_log() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A plan that tolerates no rebound faults at the first impact: every run fails. (`[plan]`
    // is the paper file's last table.)
    let text = common::paper_with_run("duration = 16.0") + "max_rebounds = 1\n";
    std::fs::write(d.join("fault.toml"), text).unwrap();
    let runs: Vec<Child> = (0..8)
        .map(|_| spawn(&["run", "fault.toml", "-o", "fault.mcap", "-q"], d))
        .collect();
    for run in runs {
        assert_eq!(run.wait_with_output().unwrap().status.code(), Some(1));
    }
    let logs: Vec<String> = files(d)
        .into_iter()
        .filter(|n| n.starts_with("fault.failed"))
        .collect();
    assert_eq!(logs.len(), 8, "{logs:?}");
    for log in &logs {
        let bytes = std::fs::read(d.join(log)).unwrap();
        assert!(
            mcap::Summary::read(&bytes).unwrap().is_some(),
            "{log} is finished"
        );
    }
    no_partials(d);
}

fn wait_for(mut condition: impl FnMut() -> bool, what: &str) {
    let start = Instant::now();
    while !condition() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn partial_of(dir: &Path) -> Option<PathBuf> {
    std::fs::read_dir(dir)
        .ok()?
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().contains(".partial"))
}

fn signal(child: &Child, name: &str) {
    let status = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// A run long enough to be stopped: hover for 20 000 s (a few seconds of wall time), every
/// 10th tick logged (the whole run would exceed the log's limit).
fn long_run(dir: &Path, output: &str) -> Child {
    let hover = hover();
    let child = spawn(
        &[
            "run",
            &hover,
            "-o",
            output,
            "--set",
            "run.duration=20000",
            "--set",
            "run.log_every=10",
            "-q",
        ],
        dir,
    );
    // Wait until the log is being written.
    wait_for(
        || partial_of(dir).is_some_and(|p| std::fs::metadata(p).is_ok_and(|m| m.len() > 1 << 20)),
        "the log to grow",
    );
    child
}

#[test]
fn sigint_and_sigterm_finish_the_log_and_exit_130_and_143() {
    for (name, code) in [("INT", 130), ("TERM", 143)] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let child = long_run(d, "long.mcap");
        signal(&child, name);
        let output = child.wait_with_output().unwrap();
        assert_eq!(
            output.status.code(),
            Some(code),
            "{name}: {}",
            stderr(&output)
        );
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(stdout.contains("end      interrupted"), "{stdout}");
        assert!(
            stdout.contains("phase    hover"),
            "the timeline so far: {stdout}"
        );
        assert!(stderr(&output).contains(&format!("interrupted by SIG{name}")));
        // The log is kept under the failed-run name, finished and indexed.
        let bytes = std::fs::read(d.join("long.failed.mcap")).unwrap();
        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .expect("a finished log");
        assert!(summary.stats.unwrap().message_count > 1000);
        let last = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .filter(|m| m.channel.topic == "/dfmav/events")
            .last()
            .unwrap();
        let fields = common::protobuf_fields(&last.data);
        assert_eq!(common::field(&fields, 3).unwrap().text(), "interrupted");
        assert!(!d.join("long.mcap").exists());
        no_partials(d);
    }
}

#[test]
fn a_killed_runs_log_is_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut child = long_run(d, "killed.mcap");
    child.kill().unwrap();
    let _ = child.wait();
    let partial = partial_of(d).expect("SIGKILL leaves the partial file");
    // Not readable as it is: no summary.
    let bytes = std::fs::read(&partial).unwrap();
    assert!(mcap::Summary::read(&bytes).map_or(true, |s| s.is_none()));
    let name = partial.file_name().unwrap().to_string_lossy().into_owned();
    let output = dfmav(&["log", "recover", &name, "-o", "recovered.mcap"], d);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    let report = String::from_utf8_lossy(&output.stdout);
    assert!(report.contains("message"), "{report}");
    let bytes = std::fs::read(d.join("recovered.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("indexed");
    let kept = summary.stats.unwrap().message_count;
    assert!(kept > 1000, "{kept}");
    assert!(
        report.contains(&kept.to_string()),
        "the count is reported: {report}"
    );
    // Every kept message decodes and the states come in time order.
    let mut last = -1.0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        if message.channel.topic == "/dfmav/state" {
            let t = common::field(&common::protobuf_fields(&message.data), 1)
                .unwrap()
                .f64();
            assert!(t > last);
            last = t;
        }
    }
    // Recovering onto an existing file needs --force; onto the input is refused.
    let again = dfmav(&["log", "recover", &name, "-o", "recovered.mcap"], d);
    assert_eq!(again.status.code(), Some(2));
    let onto_input = dfmav(&["log", "recover", &name, "-o", &name, "--force"], d);
    assert_eq!(onto_input.status.code(), Some(2));
}

#[test]
fn long_runs_keep_bounded_summaries_and_short_lines() {
    // The paper plan flown for 2000 s: after the departure the position leaves the plausible
    // range and the controller raises `invalid_measurement` at every tick.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let output = dfmav(
        &[
            "run",
            &common::repo("scenarios/paper_dock_undock.toml")
                .display()
                .to_string(),
            "--no-log",
            "--set",
            "run.duration=2000",
            "--summary-json",
            "summary.json",
        ],
        d,
    );
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
    assert!(
        output.stdout.len() < 20_000,
        "{} bytes of timeline",
        output.stdout.len()
    );
    assert!(output.stderr.len() < 2_000, "{}", stderr(&output));
    for line in String::from_utf8_lossy(&output.stdout).lines() {
        assert!(line.len() < 300, "{line}");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("summary.json")).unwrap()).unwrap();
    let faults = json["faults"].as_array().unwrap();
    assert!(faults.len() <= 8, "one record per kind: {faults:?}");
    let invalid = faults
        .iter()
        .find(|f| f["kind"] == "invalid_measurement")
        .expect("the invalid measurements");
    assert!(invalid["count"].as_u64().unwrap() > 100_000, "{invalid}");
    assert!(invalid["last"].as_f64().unwrap() > invalid["t"].as_f64().unwrap());
    assert_eq!(
        json["counts"]["faults"].as_u64(),
        json["faults"]
            .as_array()
            .map(|f| f.iter().map(|r| r["count"].as_u64().unwrap()).sum())
    );
}

#[test]
fn a_log_too_large_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = [
        "run",
        &hover(),
        "-o",
        "big.mcap",
        "--set",
        "run.duration=20000",
    ]
    .map(str::to_owned);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(&args, d, "set `run.log_every` to 6 or more");
}

#[test]
fn overrides_change_the_run_and_their_errors_name_the_argument() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let paper = common::repo("scenarios/paper_dock_undock.toml")
        .display()
        .to_string();
    let output = dfmav(
        &[
            "check",
            &paper,
            "--set",
            "vehicle.wall_position=5.1",
            "--set",
            "run.fidelity=rigid",
        ],
        d,
    );
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert!(String::from_utf8_lossy(&output.stdout).contains("Rigid fidelity"));
    for (argument, expect) in [
        ("vehicle.mass=heavy", "invalid type"),
        ("vehicle.masss=1.5", "unknown field `masss`"),
        ("vehicle.mass=1e-9", "expected a value in [0.001, 1000] kg"),
        ("vehicle.wall_position=0.0", "beyond the wall"),
        ("plan.phase[99].name=x", "has no entries"),
        ("vehicle.mass", "KEY=VALUE"),
    ] {
        let output = dfmav(&["run", &paper, "--no-log", "--set", argument], d);
        assert_eq!(output.status.code(), Some(2), "{argument}");
        let message = stderr(&output);
        assert!(
            message.contains(&format!("--set {argument}")) || message.contains(argument),
            "{argument}: {message}"
        );
        assert!(
            message.contains(expect),
            "{argument}: `{expect}` not in {message}"
        );
    }
    // The override reaches the run: a wall moved by 10 cm moves the first impact.
    let moved = dfmav(
        &[
            "run",
            &paper,
            "--no-log",
            "--set",
            "run.duration=16",
            "--set",
            "vehicle.wall_position=5.1",
            "--summary-json",
            "moved.json",
        ],
        d,
    );
    let nominal = dfmav(
        &[
            "run",
            &paper,
            "--no-log",
            "--set",
            "run.duration=16",
            "--summary-json",
            "nominal.json",
        ],
        d,
    );
    assert_eq!(nominal.status.code(), Some(3), "{}", stderr(&nominal));
    let _ = moved;
    let t = |file: &str| {
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join(file)).unwrap()).unwrap();
        json["impacts"][0]["t"].as_f64().unwrap()
    };
    assert!(t("moved.json") > t("nominal.json") + 0.05);
}

/// Writes `text` to `test.toml`, checks it, and asserts exit 2 with `line`, `key` and `expect`.
fn rejects_text(text: &[u8], line: usize, key: &str, expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("test.toml"), text).unwrap();
    let output = dfmav(&["check", "test.toml"], dir.path());
    let message = stderr(&output);
    assert_eq!(output.status.code(), Some(2), "{message}");
    assert!(
        message.contains(&format!("test.toml:{line}:")),
        "line {line}: {message}"
    );
    if !key.is_empty() {
        assert!(
            message.contains(&format!("`{key}`")),
            "key {key}: {message}"
        );
    }
    assert!(message.contains(expect), "`{expect}` not in {message}");
}

#[test]
fn messages_name_the_key_the_user_wrote() {
    let phases =
        "[[plan.phase]]\nname = \"hover\"\nshape = \"lateral\"\nconstant = 3.0\nvalue = 0.0\n";
    // A non-finite value inside a phase names its key and line.
    rejects_text(
        format!("{phases}rate = nan\n").as_bytes(),
        6,
        "plan.phase[0].rate",
        "expected a finite number",
    );
    rejects_text(
        format!("{phases}rate = 0.0\nlaw = {{ kind = \"accelerate\", accel = inf }}\n").as_bytes(),
        7,
        "plan.phase[0].law.accel",
        "expected a finite number",
    );
    // A derived value that fails names the key the file sets.
    rejects_text(
        b"[vehicle]\nwall_position = 0.0\n",
        2,
        "vehicle.wall_position",
        "beyond the wall",
    );
    rejects_text(
        b"[vehicle]\nmass = 1e-9\n",
        2,
        "vehicle.mass",
        "[0.001, 1000] kg",
    );
    rejects_text(b"[vehicle]\nmass = 0.01\n", 2, "vehicle.mass", "thrust_max");
    // Duplicate keys are named.
    rejects_text(
        b"[vehicle]\nmass = 1.5\nmass = 1.6\n",
        3,
        "vehicle.mass",
        "duplicate key",
    );
    // Invalid UTF-8 gives the byte offset.
    rejects_text(
        b"[run]\nduration = 4\xff5.0\n",
        2,
        "",
        "invalid byte at offset 18",
    );
    // Bounded memory and time.
    rejects_text(
        b"[impact]\nzeno_impacts = 4294967295\n",
        2,
        "impact.zeno_impacts",
        "[1, 1000]",
    );
    rejects_text(
        b"[run]\nduration = 1e5\nstep = 1e-6\n",
        2,
        "run.duration",
        "integration steps",
    );
    // A 1 MB key is cut in the message.
    let mut huge = b"[vehicle]\n".to_vec();
    huge.extend(std::iter::repeat_n(b'k', 1 << 20));
    huge.extend(b" = 1\n");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("huge.toml"), &huge).unwrap();
    let output = dfmav(&["check", "huge.toml"], dir.path());
    assert_eq!(output.status.code(), Some(2));
    assert!(output.stderr.len() < 2_000, "{} bytes", output.stderr.len());
    assert!(stderr(&output).contains("unknown field"));
}

#[test]
fn review_cases_are_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hover = hover();
    // A summary under a name the failed run's log would take.
    refused(
        &[
            "run",
            &hover,
            "-o",
            "x.mcap",
            "--summary-json",
            "x.failed.mcap",
        ],
        d,
        "a failed run keeps its log under that name",
    );
    refused(
        &[
            "run",
            &hover,
            "-o",
            "x.mcap",
            "--summary-json",
            "x.failed.3.mcap",
        ],
        d,
        "a failed run keeps its log under that name",
    );
    // A log without an extension fails to `notes.failed` (the rule missed it before).
    refused(
        &[
            "run",
            &hover,
            "-o",
            "notes",
            "--summary-json",
            "notes.failed",
        ],
        d,
        "a failed run keeps its log under that name",
    );
    // A summary that cannot be written stops the run before it starts (nothing written).
    std::fs::write(d.join("plain"), b"a file").unwrap();
    refused(
        &[
            "run",
            &hover,
            "-o",
            "x.mcap",
            "--summary-json",
            "plain/s.json",
        ],
        d,
        "plain",
    );
    // --speed has a range.
    refused(
        &[
            "run",
            &hover,
            "--no-log",
            "--live",
            "127.0.0.1:0",
            "--speed",
            "1e-300",
        ],
        d,
        "expected a factor in [0.001, 1000000]",
    );
    // Names are bounded.
    let long = format!("name = \"{}\"\n", "n".repeat(1000));
    std::fs::write(d.join("long.toml"), long).unwrap();
    refused(&["check", "long.toml"], d, "expected at most 200 bytes");
    // A FIFO is not read (it would block).
    let fifo = d.join("fifo.toml");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    refused(&["check", "fifo.toml"], d, "not a regular file");
    refused(&["log", "recover", "fifo.toml"], d, "not a regular file");
}

#[test]
fn plan_overrides_act_on_a_file_without_a_plan_and_name_the_argument() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("noplan.toml"), "[run]\nduration = 45.0\n").unwrap();
    let phases = |args: &[&str]| {
        let output = dfmav(args, d);
        assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
        String::from_utf8_lossy(&output.stdout).into_owned()
    };
    let paper = phases(&["check", "noplan.toml"]);
    let robust = phases(&["check", "noplan.toml", "--set", "plan.builtin=robust"]);
    assert!(paper.contains("18 phases"), "{paper}");
    assert!(
        !robust.contains("18 phases"),
        "the override chose the robust plan: {robust}"
    );
    refused(
        &["check", "noplan.toml", "--set", "plan.builtin=nosuch"],
        d,
        "--set plan.builtin=nosuch",
    );
    // A conflict an override causes names the override, not the file's line.
    let dock = common::repo("scenarios/dock_slide_undock.toml")
        .display()
        .to_string();
    for (argument, expect) in [
        ("plan.builtin=paper", "give either `builtin` or phases"),
        ("plan.phase[1].law.kind=trapezoid", "a `trapezoid` law"),
    ] {
        let output = dfmav(&["check", &dock, "--set", argument], d);
        let message = stderr(&output);
        assert_eq!(output.status.code(), Some(2), "{message}");
        assert!(
            message.contains(&format!("--set {argument}")),
            "{argument}: {message}"
        );
        assert!(message.contains(expect), "{argument}: {message}");
    }
}

#[test]
fn sighup_stops_the_run_like_sigint() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let child = long_run(d, "hup.mcap");
    signal(&child, "HUP");
    let output = child.wait_with_output().unwrap();
    assert_eq!(output.status.code(), Some(129), "{}", stderr(&output));
    assert!(d.join("hup.failed.mcap").exists());
    no_partials(d);
}
