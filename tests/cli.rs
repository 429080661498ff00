//! The `dfmav` binary: bad input of every class is rejected with file, line, column and key
//! (exit 2); a run that ends in a fault exits 1; a good run exits 0.

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn dfmav(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the binary runs")
}

/// Writes `text` to `test.toml`, runs `check` and `run --no-log` on it, and checks both reject
/// it with exit code 2 and a message that names `line` and `key` and contains `expect`.
fn rejects(text: &str, line: usize, key: &str, expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("test.toml"), text).unwrap();
    for args in [
        &["check", "test.toml"][..],
        &["run", "test.toml", "--no-log"][..],
    ] {
        let output = dfmav(args, dir.path());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(
            output.status.code(),
            Some(2),
            "{args:?} on\n{text}\nstderr: {stderr}"
        );
        assert!(
            stderr.contains(&format!("test.toml:{line}:")),
            "line {line} not named: {stderr}"
        );
        if !key.is_empty() {
            assert!(
                stderr.contains(&format!("`{key}`")),
                "key {key} not named: {stderr}"
            );
        }
        assert!(stderr.contains(expect), "`{expect}` not in: {stderr}");
    }
}

#[test]
fn unknown_key() {
    rejects(
        "[vehicle]\nmass = 1.5\nmasss = 1.5\n",
        3,
        "vehicle.masss",
        "unknown field `masss`",
    );
    rejects("speed = 3\n", 1, "speed", "unknown field `speed`");
    rejects(
        "[[plan.phase]]\nname = \"a\"\nshape = \"lateral\"\nlaw = { kind = \"coast\", acel = 1.0 }\n",
        4,
        "plan.phase[0].law.acel",
        "unknown field `acel`",
    );
}

#[test]
fn wrong_type() {
    rejects(
        "[run]\nduration = \"long\"\n",
        2,
        "run.duration",
        "invalid type",
    );
    rejects(
        "[run]\nfidelity = \"exact\"\n",
        2,
        "run.fidelity",
        "unknown variant `exact`",
    );
    rejects(
        "[[plan.phase]]\nname = \"a\"\nshape = \"lateral\"\nvalue = \"here\"\n",
        4,
        "plan.phase[0].value",
        "expected a number, \"keep\" or \"measured\"",
    );
}

#[test]
fn out_of_range_or_non_physical() {
    rejects(
        "[run]\nstep = 0.5\n",
        2,
        "run.step",
        "expected a value in [1e-6, 0.1] s, found 0.5",
    );
    rejects(
        "[vehicle]\nmass = -1.5\n",
        2,
        "vehicle.mass",
        "expected a value in [0.001, 1000] kg, found -1.5",
    );
    rejects(
        "\n[vehicle]\nthrust_min = 40.0\n",
        3,
        "vehicle.thrust_min",
        "must be greater than `thrust_min`",
    );
    rejects(
        "[vehicle]\nrestitution = 1.5\n",
        2,
        "vehicle.restitution",
        "expected a value in [1e-6, 1] -, found 1.5",
    );
    rejects("[initial]\nx = 4.8\n", 2, "initial.x", "beyond the wall");
    // Issue 19's reproducer 2: a wall whose law the robust plan's design cannot fly is an error
    // at plan construction that says why, not a run that crawls until its duration ends.
    rejects(
        "[vehicle]\nimpact_damping = 62.5\n[plan]\nbuiltin = \"robust\"\n",
        4,
        "plan.builtin",
        "it would not fly",
    );
    rejects(
        "[sensors.noise]\ntheta = -0.1\n",
        2,
        "sensors.noise.theta",
        "expected a value in [0, 1000] rad, found -0.1",
    );
}

#[test]
fn tick_not_a_multiple_of_the_step() {
    rejects(
        "[run]\nstep = 0.001\ntick = 0.0015\n",
        3,
        "run.tick",
        "whole multiple of the step",
    );
}

#[test]
fn empty_or_inconsistent_plan() {
    rejects("[plan]\nmax_rebounds = 3\n", 1, "plan", "the plan is empty");
    let unknown_target = "[[plan.phase]]\nname = \"hover\"\nshape = \"lateral\"\nconstant = 3.0\nvalue = 0.0\nrate = 0.0\ntriggers = [{ elapsed = 1.0, next = \"nowhere\" }]\n";
    rejects(
        unknown_target,
        7,
        "plan.phase[0].triggers[0].next",
        "no phase is named `nowhere`",
    );
    let two_conditions = "[[plan.phase]]\nname = \"hover\"\nshape = \"lateral\"\nconstant = 3.0\nvalue = 0.0\nrate = 0.0\ntriggers = [{ elapsed = 1.0, at = 2.0, next = \"hover\" }]\n";
    rejects(
        two_conditions,
        7,
        "plan.phase[0].triggers[0]",
        "exactly one condition",
    );
    let keep_at_start = "[[plan.phase]]\nname = \"hover\"\nshape = \"lateral\"\nconstant = 3.0\n\n[[plan.phase]]\nname = \"wall\"\nshape = \"slide\"\nconstant = \"measured\"\nvalue = \"measured\"\nrate = 0.0\n";
    rejects(keep_at_start, 1, "plan.phase[0]", "cannot `keep`");
    let no_contact_phase = "[[plan.phase]]\nname = \"hover\"\nshape = \"lateral\"\nconstant = 3.0\nvalue = 0.0\nrate = 0.0\n";
    rejects(
        no_contact_phase,
        1,
        "plan",
        "safe_contact must be a wall-contact phase",
    );
    let tight_trapezoid = "[[plan.phase]]\nname = \"hover\"\nshape = \"lateral\"\nconstant = 3.0\nvalue = 0.0\nrate = 0.0\nlaw = { kind = \"trapezoid\", peak_rate = 1.0, accel = 0.1, duration = 5.0 }\n";
    rejects(
        tight_trapezoid,
        7,
        "plan.phase[0].law.duration",
        "longer than the duration",
    );
}

#[test]
fn malformed_toml_and_missing_file() {
    rejects("[run\nstep = 0.001\n", 1, "", "");
    let dir = tempfile::tempdir().unwrap();
    let output = dfmav(&["run", "missing.toml", "--no-log"], dir.path());
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("cannot read the file"));
}

#[test]
fn exit_codes_of_runs() {
    let dir = tempfile::tempdir().unwrap();
    let hover = common::repo("scenarios/hover.toml");
    let summary = dir.path().join("summary.json");
    let output = dfmav(
        &[
            "run",
            hover.to_str().unwrap(),
            "-o",
            "hover.mcap",
            "--summary-json",
            summary.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(dir.path().join("hover.mcap").exists());
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    for field in [
        "impacts",
        "releases",
        "mode_switches",
        "faults",
        "termination",
        "input_box_ok",
        "finite",
        "final_state",
    ] {
        assert!(json.get(field).is_some(), "summary lacks `{field}`");
    }
    // A plan without a goal phase: flying the duration without a fault is its goal.
    assert_eq!(json["termination"], "mission_complete");
    assert_eq!(json["final_phase"], "hover");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("phase    hover"), "{stdout}");

    // The paper plan cut short of its goal (a release, then `depart`): `timed_out`, naming the
    // phase, exit 3, the log under its own name.
    let text = common::paper_with_run("duration = 20.0");
    std::fs::write(dir.path().join("short.toml"), text).unwrap();
    let summary = dir.path().join("short.json");
    let output = dfmav(
        &[
            "run",
            "short.toml",
            "-o",
            "short.mcap",
            "--summary-json",
            summary.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert_eq!(output.status.code(), Some(3));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("timed out") && stderr.contains("`approach`"),
        "{stderr}"
    );
    assert!(dir.path().join("short.mcap").exists());
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    assert_eq!(json["termination"], "timed_out");
    assert_eq!(json["final_phase"], "approach");
    assert!(json["goal_time"].is_null());
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("end      timed_out in `approach`"),
        "{stdout}"
    );

    // A plan that tolerates no rebound ends in a controller fault at the first impact: exit 1,
    // log under a failed name. (`[plan]` is the paper file's last table.)
    let text = common::paper_with_run("duration = 16.0") + "max_rebounds = 1\n";
    std::fs::write(dir.path().join("fault.toml"), text).unwrap();
    let output = dfmav(&["run", "fault.toml", "-o", "fault.mcap"], dir.path());
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("run ended in a fault: repeated_rebounds"),
        "{stderr}"
    );
    assert!(dir.path().join("fault.failed.mcap").exists());
    assert!(!dir.path().join("fault.mcap").exists());
}
