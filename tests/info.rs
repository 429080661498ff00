//! `dfmav info` on a finished log, a failed one, a log cut short and its recovered rewrite.

use std::path::Path;
use std::process::{Command, Output};

fn dfmav(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn scenario() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/envelope_approach.toml"
    )
    .to_owned()
}

fn info_json(log: &str, dir: &Path) -> serde_json::Value {
    let out = dfmav(&["info", log, "--json"], dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn channel<'a>(review: &'a serde_json::Value, topic: &str) -> &'a serde_json::Value {
    review["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == topic)
        .unwrap()
}

#[test]
fn info_on_a_finished_log_agrees_with_the_run_summary() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario();
    let run = dfmav(
        &[
            "run",
            &s,
            "-o",
            "run.mcap",
            "--summary-json",
            "summary.json",
            "-q",
            "--set",
            "run.duration=12.0",
        ],
        dir.path(),
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    let review = info_json("run.mcap", dir.path());
    assert_eq!(review["metadata"]["name"], "envelope_approach");
    assert_eq!(review["metadata"]["fidelity"], "paper");
    assert_eq!(review["metadata"]["overrides"], "run.duration=12.0");
    assert_eq!(review["metadata"]["hash"].as_str().unwrap().len(), 16);
    assert!(review["damage"].is_null());
    // One state per 1 ms tick over 12 s.
    let state = channel(&review, "/dfmav/state");
    assert_eq!(state["messages"], 12_001);
    assert!((state["rate_hz"].as_f64().unwrap() - 1000.0).abs() < 1e-6);
    assert_eq!(review["termination"], "the plan reached its goal");
    assert_eq!(review["inputs_in_box"], summary["input_box_ok"]);
    // The per-phase errors computed from /dfmav/state match the simulator's own (f32 in the log).
    let from_log = review["phases"].as_array().unwrap();
    let from_run = summary["phases"].as_array().unwrap();
    assert_eq!(from_log.len(), from_run.len());
    for (a, b) in from_log.iter().zip(from_run) {
        assert_eq!(a["name"], b["phase"]);
        for key in [
            "max_error_x",
            "max_error_z",
            "max_error_theta",
            "max_error_beta",
            "max_step_theta_ref",
        ] {
            let (a, b) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
            assert!((a - b).abs() <= 1e-6 * (1.0 + b.abs()), "{key}: {a} vs {b}");
        }
    }
    let impacts = review["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == "impact")
        .count();
    assert_eq!(
        impacts as u64,
        summary["counts"]["impacts"].as_u64().unwrap()
    );
    let text = dfmav(&["info", "run.mcap"], dir.path());
    let text = String::from_utf8(text.stdout).unwrap();
    for expect in [
        "envelope_approach (hash",
        "/dfmav/state",
        "1000.00 Hz",
        "termination  the plan reached its goal",
        "inputs inside the box  yes",
        "hover",
    ] {
        assert!(text.contains(expect), "{expect}:\n{text}");
    }
}

#[test]
fn info_on_a_failed_log_a_cut_log_and_its_recovery() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario();
    // The speed limit trips in the approach: a controller fault, kept as run.failed.mcap.
    let run = dfmav(
        &[
            "run",
            &s,
            "-o",
            "run.mcap",
            "-q",
            "--set",
            "run.duration=12.0",
            "--set",
            "controller.limits.speed=0.05",
        ],
        dir.path(),
    );
    assert_eq!(run.status.code(), Some(1));
    let failed = info_json("run.failed.mcap", dir.path());
    let faults: Vec<_> = failed["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == "fault")
        .collect();
    let termination = failed["termination"].as_str().unwrap();
    // The run's own report names the same ending.
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        !faults.is_empty() && stderr.contains(termination),
        "{stderr}\n{failed}"
    );
    // A log cut in the middle (as by SIGKILL): read up to the damage, then recovered.
    let whole = std::fs::read(dir.path().join("run.failed.mcap")).unwrap();
    std::fs::write(dir.path().join("cut.mcap"), &whole[..whole.len() / 2]).unwrap();
    let cut = info_json("cut.mcap", dir.path());
    let cut_states = channel(&cut, "/dfmav/state")["messages"].as_u64().unwrap();
    assert!(cut_states > 1000 && cut_states < 12_001, "{cut_states}");
    assert!(cut["termination"].is_null());
    let recover = dfmav(
        &["log", "recover", "cut.mcap", "-o", "recovered.mcap"],
        dir.path(),
    );
    assert!(
        recover.status.success(),
        "{}",
        String::from_utf8_lossy(&recover.stderr)
    );
    let recovered = info_json("recovered.mcap", dir.path());
    assert!(recovered["damage"].is_null(), "{}", recovered["damage"]);
    assert_eq!(recovered["metadata"]["hash"], failed["metadata"]["hash"]);
    let states = channel(&recovered, "/dfmav/state")["messages"]
        .as_u64()
        .unwrap();
    assert!(
        states >= cut_states - 1000 && states < 12_001,
        "{states} vs {cut_states}"
    );
    assert!(!recovered["phases"].as_array().unwrap().is_empty());
    // Not a log: a clear error, exit code 2.
    let not_log = dfmav(&["info", &s], dir.path());
    assert_eq!(not_log.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&not_log.stderr).contains("not an MCAP file"));
}
