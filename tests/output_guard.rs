//! Issue 18, item 2: an output reached through a missing directory (`nodir/../input`), a
//! symbolic link or `..` is compared with the inputs as the write will reach it, and a refused
//! command creates no directory.

use std::path::Path;
use std::process::{Command, Output};

fn dfmav(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

const SCENARIO: &str = "[run]\nduration = 0.2\n[plan]\nbuiltin = \"paper\"\n";
const SWEEP: &str = "name = \"s\"\nscenario = \"sc.toml\"\n\n[[vary]]\nkey = \"vehicle.wall_position\"\ngrid = [4.9, 5.0]\n";

/// A scratch directory with the scenario `sc.toml`, the sweep `s.toml`, two sweep CSVs, an
/// existing directory `d` and a symbolic link `up` to `d/..` (the scratch directory itself).
fn scratch() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("sc.toml"), SCENARIO).unwrap();
    std::fs::write(dir.path().join("s.toml"), SWEEP).unwrap();
    std::fs::create_dir(dir.path().join("d")).unwrap();
    std::os::unix::fs::symlink(dir.path().join("d/.."), dir.path().join("up")).unwrap();
    for (shard, name) in [("1/2", "a.csv"), ("2/2", "b.csv")] {
        let out = dfmav(
            &["sweep", "s.toml", "-q", "--shard", shard, "-o", name],
            dir.path(),
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    dir
}

fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut entries: Vec<_> = walk(dir, dir);
    entries.sort();
    entries
}

fn walk(root: &Path, dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let entry = entry.unwrap();
        let path = entry.path();
        let name = path.strip_prefix(root).unwrap().display().to_string();
        let kind = entry.file_type().unwrap();
        if kind.is_symlink() {
            out.push((name, b"link".to_vec()));
        } else if kind.is_dir() {
            out.push((name.clone(), b"dir".to_vec()));
            out.extend(walk(root, &path));
        } else {
            out.push((name, std::fs::read(&path).unwrap()));
        }
    }
    out
}

/// Runs `args` and checks it is refused (exit 2, naming the input) and changes nothing.
fn refused(args: &[&str], input: &str) {
    let dir = scratch();
    let before = snapshot(dir.path());
    let out = dfmav(args, dir.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(stderr.contains(input), "{args:?}: {stderr}");
    assert_eq!(
        snapshot(dir.path()),
        before,
        "{args:?} changed the directory: {stderr}"
    );
}

#[test]
fn an_input_reached_through_a_missing_directory_is_refused_and_nothing_is_created() {
    // The four reproducers of issue 18.
    refused(
        &["run", "sc.toml", "-o", "nodir/../sc.toml", "--force", "-q"],
        "sc.toml",
    );
    refused(
        &[
            "run",
            "sc.toml",
            "--summary-json",
            "nd/../sc.toml",
            "--force",
            "-q",
        ],
        "sc.toml",
    );
    refused(
        &["sweep", "s.toml", "-q", "-o", "sub/../s.toml", "--force"],
        "s.toml",
    );
    refused(
        &[
            "sweep",
            "merge",
            "a.csv",
            "b.csv",
            "-o",
            "nd/../a.csv",
            "--force",
        ],
        "a.csv",
    );
    // Variants: deeper missing directories, `..` through an existing one, a symbolic link to
    // the directory, and the sweep's scenario (an input too).
    refused(
        &["run", "sc.toml", "-o", "x/y/../../sc.toml", "--force", "-q"],
        "sc.toml",
    );
    refused(
        &["run", "sc.toml", "-o", "d/../sc.toml", "--force", "-q"],
        "sc.toml",
    );
    refused(
        &[
            "run",
            "sc.toml",
            "-o",
            "d/new/../../sc.toml",
            "--force",
            "-q",
        ],
        "sc.toml",
    );
    refused(
        &["run", "sc.toml", "-o", "up/sc.toml", "--force", "-q"],
        "sc.toml",
    );
    refused(
        &[
            "run",
            "sc.toml",
            "-o",
            "up/nodir/../sc.toml",
            "--force",
            "-q",
        ],
        "sc.toml",
    );
    refused(
        &[
            "sweep",
            "s.toml",
            "-q",
            "-o",
            "n1/n2/../../sc.toml",
            "--force",
        ],
        "sc.toml",
    );
    // Without --force an existing file reached that way is refused as existing.
    refused(&["run", "sc.toml", "-o", "nodir/../a.csv", "-q"], "a.csv");
}

#[test]
fn a_command_refused_after_its_checks_leaves_no_directory() {
    let dir = scratch();
    let before = snapshot(dir.path());
    // Refused by its checks (a directory at the summary's name): the log's new directory is
    // not made.
    std::fs::create_dir(dir.path().join("d/taken.json")).unwrap();
    let out = dfmav(
        &[
            "run",
            "sc.toml",
            "-o",
            "new/run.mcap",
            "--summary-json",
            "d/taken.json",
            "-q",
        ],
        dir.path(),
    );
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir(dir.path().join("d/taken.json")).unwrap();
    assert_eq!(snapshot(dir.path()), before);
    // A run that writes keeps the directories it made.
    let out = dfmav(
        &["run", "sc.toml", "-o", "new/deeper/run.mcap", "-q"],
        dir.path(),
    );
    // 0.2 s of the paper plan: `timed_out` (exit 3), its log written.
    assert!(
        out.status.code() == Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.path().join("new/deeper/run.mcap").is_file());
}

#[test]
fn a_summary_the_disk_does_not_take_is_a_failed_output_not_invalid_input() {
    // Issue 18, item 16: a full disk under --summary-json exited 2 ("invalid input") after the
    // run. A file size limit of 0 (with SIGXFSZ ignored, every write to a file fails with
    // EFBIG, as on a full disk) stands in for the full disk.
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new("bash")
        .arg("-c")
        .arg(r#"trap '' XFSZ; ulimit -f 0; exec "$0" "$@""#)
        .arg(env!("CARGO_BIN_EXE_dfmav"))
        .args([
            "run",
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/scenarios/paper_dock_undock.toml"
            ),
            "--set",
            "run.duration=0.5",
            "--no-log",
            "-q",
            "--summary-json",
            "summary.json",
        ])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("cannot write"), "{stderr}");
    assert!(stderr.contains("File too large"), "{stderr}");
    // Nothing half-written is left: no summary, no partial file.
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}
