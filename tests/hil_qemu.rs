//! Hardware in the loop against the emulated MCU: `dfmav run --hil-spawn=qemu` boots the
//! firmware's flight image (`firmware/`, `dfmav-firmware-link`) in `qemu-system-arm -M
//! mps2-an386` and drives it over UART0 on a loopback TCP connection, in lockstep (about 350
//! round trips a second, so 2 s of the paper plan); `--hil-spawn=qemu-semihosting` over the
//! semihosting pipes (about 16 000 a second, so the whole paper scenario).
//!
//! These tests need QEMU (`scripts/firmware-setup.sh`) and the image (built by
//! `scripts/firmware-bench.sh`), so `cargo test` skips them (`#[ignore]`) and the test command
//! (`scripts/test.sh`) runs them with `--ignored` right after `firmware-bench.sh`. Run that
//! way, a missing emulator or image fails them with what to run. Every wait is bounded.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const PAPER: &str = "scenarios/paper_dock_undock.toml";
const ROBUST: &str = "scenarios/robust_dock.toml";
const NEEDS: &str = "needs qemu-system-arm and the firmware image: scripts/test.sh runs it after firmware-bench.sh (cargo test --test hil_qemu -- --ignored)";

/// The tests look for leftover emulators of the same image, so they run one at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn repo(path: &str) -> String {
    format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))
}

/// The flight image of a `--hil-spawn` kind where the binary under test looks for it
/// (`dfmav_hil::qemu::image`), and QEMU's machine for it.
fn image_of(kind: &str) -> (PathBuf, &'static str) {
    let (variable, dir, machine) = if kind == "qemu-stm32" {
        ("DFMAV_FIRMWARE_STM32", "firmware-stm32", "netduinoplus2")
    } else {
        ("DFMAV_FIRMWARE", "firmware", "mps2-an386")
    };
    (image_in(variable, dir), machine)
}

fn image_in(variable: &str, dir: &str) -> PathBuf {
    if let Some(path) = std::env::var_os(variable) {
        return path.into();
    }
    let tail = format!("{dir}/thumbv7em-none-eabihf/release/dfmav-firmware-link");
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(target) => Path::new(&target).join(tail),
        None => Path::new(env!("CARGO_BIN_EXE_dfmav"))
            .parent()
            .and_then(Path::parent)
            .expect("the binary is in a target directory")
            .join(tail),
    }
}

/// Fails, saying what to run, when the emulator or the image is missing: in CI both are
/// installed and built before this test runs, so a missing one is a broken setup, not a skip.
fn require_qemu_and_image(kind: &str) -> (PathBuf, &'static str) {
    let qemu = std::env::var("DFMAV_QEMU").unwrap_or_else(|_| "qemu-system-arm".into());
    let found = Command::new(&qemu)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        found,
        "{qemu} is not installed: run scripts/firmware-setup.sh (as root) first"
    );
    let (image, machine) = image_of(kind);
    assert!(
        image.is_file(),
        "the firmware image {} is missing: run scripts/firmware-bench.sh first",
        image.display()
    );
    (image, machine)
}

/// QEMU processes still running this worktree's image on `machine`.
fn emulators_of(image: &Path, machine: &str) -> Vec<u32> {
    let needle = image.to_string_lossy().into_owned();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(Result::ok)
        .filter_map(|entry| entry.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|cmdline| {
                let text = String::from_utf8_lossy(&cmdline);
                text.contains(machine) && text.contains(&needle)
            })
        })
        .collect()
}

fn wait_bounded(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Ok(Some(_)) = child.try_wait() {
            return child.wait_with_output().unwrap();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    panic!("dfmav still running after {limit:?}");
}

fn dfmav(args: &[&str], dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs")
}

/// Every message of a log but those of `/dfmav/link` (retries, which the emulator's first
/// frames or a loaded machine may cause, change nothing else): (topic, log time, bytes).
fn messages_without_link(log: &[u8]) -> Vec<(String, u64, Vec<u8>)> {
    mcap::MessageStream::new(log)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic != "/dfmav/link")
        .map(|m| (m.channel.topic.clone(), m.log_time, m.data.to_vec()))
        .collect()
}

fn summary(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn two_seconds_of_the_paper_plan_on_the_emulated_mcu_are_bit_identical_to_the_in_process_f32_run() {
    lockstep_is_bit_identical("qemu", PAPER, &["run.duration=2"], 2001, false);
}

#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn two_seconds_on_the_stm32f405_over_its_usart_are_bit_identical_to_the_in_process_f32_run() {
    // The second board (issue 21): the same flight loop on the vendor PAC's USART1, in QEMU's
    // netduinoplus2; the robust plan arrives in the upload over that USART.
    lockstep_is_bit_identical("qemu-stm32", PAPER, &["run.duration=2"], 2001, false);
    lockstep_is_bit_identical("qemu-stm32", ROBUST, &["run.duration=2"], 2001, false);
}

#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn two_seconds_with_the_imu_and_the_estimator_on_the_emulated_mcu_are_bit_identical_too() {
    // The sensor frames carry the IMU samples and the fixes, the estimator runs on the MCU (its
    // settings arrive in the upload), and the full telemetry brings its report back for
    // /dfmav/estimate.
    lockstep_is_bit_identical(
        "qemu",
        PAPER,
        &["run.duration=2", "sensors.kind=\"imu\""],
        2001,
        false,
    );
}

/// Every scenario of `scenarios/` but the paper's (the image's default) reaches the image in
/// the handshake's upload, over UART0, and flies there as it does in process.
#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn every_scenario_is_uploaded_to_the_emulated_mcu_and_flown_bit_identically() {
    for scenario in [
        "scenarios/hover.toml",
        ROBUST,
        "scenarios/dock_slide_undock.toml",
        "scenarios/gusty_dock.toml",
    ] {
        lockstep_is_bit_identical("qemu", scenario, &["run.duration=2"], 2001, false);
    }
}

/// The worked example of `docs/scenario.md` (a custom plan, taken from the document itself).
#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn the_custom_plan_of_the_scenario_guide_is_uploaded_and_flown_bit_identically() {
    let guide = std::fs::read_to_string(repo("docs/scenario.md")).unwrap();
    let example = guide
        .split("## Worked example: a custom plan")
        .nth(1)
        .and_then(|rest| rest.split("```toml\n").nth(1))
        .and_then(|rest| rest.split("```").next())
        .expect("the guide's worked example");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hover_dock_slide.toml");
    std::fs::write(&path, example).unwrap();
    lockstep_is_bit_identical(
        "qemu",
        path.to_str().unwrap(),
        &["run.duration=2"],
        2001,
        false,
    );
}

#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn the_whole_paper_scenario_over_the_semihosting_link_is_bit_identical_to_the_in_process_f32_run() {
    // Fast enough for all of it: both impacts, the wall contact, the release interrupt.
    lockstep_is_bit_identical("qemu-semihosting", PAPER, &[], 45_002, false);
}

#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn the_whole_robust_scenario_uploaded_over_the_semihosting_link_is_bit_identical_too() {
    // The robust plan is not the image's: all of it, docking, slide, release and departure,
    // flown on the configuration the handshake uploaded.
    lockstep_is_bit_identical("qemu-semihosting", ROBUST, &[], 40_002, false);
}

#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn the_paper_scenario_over_a_signed_link_to_the_emulated_mcu_is_bit_identical_too() {
    // The firmware reads link.key at boot (the emulator's stand-in for a provisioned key), then
    // checks and signs every frame.
    lockstep_is_bit_identical("qemu-semihosting", PAPER, &[], 45_002, true);
}

/// A scenario (with `settings`, `--set` arguments: a shorter duration, another sensor)
/// through the firmware in QEMU over `kind`, against the in-process f32 run: `evaluations`
/// ticks and interrupts, each once. A scenario that is not the image's default (the paper
/// plan) reaches it in the handshake's upload, whose cost is printed.
fn lockstep_is_bit_identical(
    kind: &str,
    scenario: &str,
    settings: &[&str],
    evaluations: u64,
    signed: bool,
) {
    let (image, machine) = require_qemu_and_image(kind);
    let spawn = format!("--hil-spawn={kind}");
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("link.key");
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::write(&key, "9f3a6c01d2e4b58779a0c3e1f24d6b8a\n").unwrap();
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    let key = key.display().to_string();
    let signing: &[&str] = if signed {
        &["--hil-key-file", &key]
    } else {
        &[]
    };
    let scenario = if scenario.starts_with('/') {
        scenario.to_owned()
    } else {
        repo(scenario)
    };
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let mut common = vec![
        "run",
        scenario.as_str(),
        "--set",
        "run.controller_precision=f32",
        "-q",
    ];
    for setting in settings {
        common.extend(["--set", setting]);
    }
    let local = wait_bounded(
        dfmav(
            &[&common[..], &["-o", "in.mcap", "--summary-json", "in.json"]].concat(),
            dir.path(),
        ),
        Duration::from_secs(60),
    );
    // A run cut short of its plan's goal ends `timed_out` (exit 3), a whole one
    // `mission_complete` (exit 0).
    let expected = local.status.code();
    assert!(matches!(expected, Some(0 | 3)), "{local:?}");
    let started = Instant::now();
    let hil = wait_bounded(
        dfmav(
            &[
                &common[..],
                &[
                    spawn.as_str(),
                    "-o",
                    "hil.mcap",
                    "--summary-json",
                    "hil.json",
                ],
                signing,
            ]
            .concat(),
            dir.path(),
        ),
        Duration::from_secs(180),
    );
    let stderr = String::from_utf8_lossy(&hil.stderr);
    assert_eq!(hil.status.code(), expected, "{NEEDS}\n{stderr}");
    // The firmware itself served the session (its semihosting line), every tick once.
    assert!(
        stderr.contains(&format!(
            "dfmav-firmware: session ended: {evaluations} evaluated"
        )),
        "{stderr}"
    );
    assert_eq!(
        stderr.contains(" replayed (signed link); "),
        signed,
        "{stderr}"
    );
    let a = std::fs::read(dir.path().join("in.mcap")).unwrap();
    let b = std::fs::read(dir.path().join("hil.mcap")).unwrap();
    let (local, remote) = (messages_without_link(&a), messages_without_link(&b));
    assert_eq!(local.len(), remote.len());
    assert!(
        local == remote,
        "the logs differ: commands, states, events or telemetry"
    );
    // A run with the IMU logs the estimator's report at every tick, through the link too.
    let estimates = remote.iter().filter(|m| m.0 == "/dfmav/estimate").count();
    let imu = settings.iter().any(|s| s.starts_with("sensors.kind"));
    assert_eq!(estimates > 0, imu, "{estimates} estimates");
    let mut remote = summary(&dir.path().join("hil.json"));
    let link = remote.as_object_mut().unwrap().remove("link").unwrap();
    assert_eq!(summary(&dir.path().join("in.json")), remote);
    let ending = if expected == Some(3) {
        "timed_out"
    } else {
        "mission_complete"
    };
    assert_eq!(remote["termination"], ending);
    // The paper plan is the image's own; any other came in the upload.
    let default = scenario.ends_with(PAPER) && !imu;
    assert_eq!(link["upload"].is_null(), default, "{link}");
    assert_eq!(link["requests"], evaluations, "{link}");
    assert_eq!(link["answered"], evaluations);
    assert_eq!(link["precision"], "f32");
    assert!(
        emulators_of(&image, machine).is_empty(),
        "QEMU still runs after the run"
    );
    eprintln!(
        "{kind}: {} {evaluations} lockstep evaluations through the emulated MCU in {:.1} s (boot included); upload {}",
        Path::new(&scenario).file_name().unwrap().to_string_lossy(),
        started.elapsed().as_secs_f64(),
        link["upload"]
    );
}

#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn qemu_is_reaped_after_a_refused_handshake_and_after_ctrl_c() {
    let (image, machine) = require_qemu_and_image("qemu");
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().unwrap();
    // The image holds the paper plan: a run at f64 is refused at the handshake.
    let refused = wait_bounded(
        dfmav(
            &[
                "run",
                &repo(PAPER),
                "--hil-spawn=qemu",
                "-q",
                "-o",
                "refused.mcap",
            ],
            dir.path(),
        ),
        Duration::from_secs(60),
    );
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("refused the handshake"), "{stderr}");
    assert!(
        emulators_of(&image, machine).is_empty(),
        "QEMU left after a refusal"
    );

    // SIGINT mid-run: the run stops as interrupted with a valid log, and QEMU goes.
    let mut child = dfmav(
        &[
            "run",
            &repo(PAPER),
            "--set",
            "run.controller_precision=f32",
            "--hil-spawn=qemu",
            "-q",
            "-o",
            "cut.mcap",
        ],
        dir.path(),
    );
    let deadline = Instant::now() + Duration::from_secs(60);
    while emulators_of(&image, machine).is_empty() {
        assert!(Instant::now() < deadline, "QEMU never started");
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_secs(2));
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = wait_bounded(child, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("run interrupted by SIGINT"), "{stderr}");
    // The simulator said `Bye`, and the firmware ended the emulation itself.
    assert!(stderr.contains("dfmav-firmware: session ended"), "{stderr}");
    let log = std::fs::read(dir.path().join("cut.failed.mcap")).unwrap();
    assert!(!messages_without_link(&log).is_empty());
    assert!(
        emulators_of(&image, machine).is_empty(),
        "QEMU left after Ctrl-C"
    );
}

/// A plan longer than the image holds (24 phases) is refused at the upload's first record, in
/// the firmware's words, exit 2, and QEMU is gone.
#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn a_plan_longer_than_the_image_holds_is_refused_by_name() {
    let (image, machine) = require_qemu_and_image("qemu");
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().unwrap();
    // 23 hover phases in a cycle, and hover.toml's two safe phases: 25.
    let hover = std::fs::read_to_string(repo("scenarios/hover.toml")).unwrap();
    let safe = &hover[hover.find("[[plan.phase]]\nname = \"retreat\"").unwrap()..];
    let mut scenario = String::from(
        "name = \"long_hover\"\n[run]\nduration = 30.0\ncontroller_precision = \"f32\"\n",
    );
    for k in 0..23 {
        scenario.push_str(&format!(
            "[[plan.phase]]\nname = \"p{k}\"\nshape = \"lateral\"\nconstant = 3.0\nvalue = 0.0\nrate = 0.0\ntriggers = [{{ elapsed = 1.0, next = \"p{}\" }}]\n",
            (k + 1) % 23
        ));
    }
    scenario.push_str(safe);
    let path = dir.path().join("long_hover.toml");
    std::fs::write(&path, scenario).unwrap();
    let out = wait_bounded(
        dfmav(
            &[
                "run",
                path.to_str().unwrap(),
                "--hil-spawn=qemu",
                "-q",
                "--no-log",
            ],
            dir.path(),
        ),
        Duration::from_secs(60),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(
            "refused this run's configuration: plan: more phases than this flight computer holds"
        ),
        "{stderr}"
    );
    assert!(
        emulators_of(&image, machine).is_empty(),
        "QEMU left after a refused upload"
    );
}

/// `dfmav param` against the firmware in QEMU, its UART0 on a TCP port: the image's 45
/// parameters in f32, a set that the next `get` sees with a new hash, a refused value named in
/// the firmware's words.
#[test]
#[ignore = "needs qemu-system-arm and the firmware image (scripts/test.sh runs it)"]
fn the_firmware_lists_gets_and_sets_its_parameters() {
    let (image, machine) = require_qemu_and_image("qemu");
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let qemu = std::env::var("DFMAV_QEMU").unwrap_or_else(|_| "qemu-system-arm".into());
    let mut emulator = Command::new(qemu)
        .args([
            "-M", machine, "-display", "none", "-monitor", "none", "-serial",
        ])
        .arg(format!(
            "tcp:127.0.0.1:{port},server=on,wait=off,nodelay=on"
        ))
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(&image)
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let link = format!("tcp://127.0.0.1:{port}");
    let param = |args: &[&str]| {
        let (action, rest) = args.split_first().unwrap();
        let out = wait_bounded(
            dfmav(&[&["param", action, &link][..], rest].concat(), dir.path()),
            Duration::from_secs(30),
        );
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    // QEMU listens once it has started.
    let deadline = Instant::now() + Duration::from_secs(20);
    let list = loop {
        let (code, out, stderr) = param(&["list"]);
        if code == Some(0) {
            break out;
        }
        assert!(
            Instant::now() < deadline,
            "no answer from the firmware: {stderr}"
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    let last = list.lines().last().unwrap();
    assert!(
        last.starts_with("45 parameters (f32), parameter hash 0x"),
        "{list}"
    );
    assert!(list.contains("\nlimits.speed = 50\n"), "{list}");
    let (code, out, stderr) = param(&["set", "limits.speed", "40"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        out.starts_with("limits.speed: 50 -> 40; parameter hash"),
        "{out}"
    );
    let (code, out, _) = param(&["get", "limits.speed"]);
    assert_eq!((code, out.trim()), (Some(0), "limits.speed = 40"));
    let (code, _, stderr) = param(&["set", "params.mass", "-1"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("params.mass: must be greater than 0"),
        "{stderr}"
    );
    let _ = emulator.kill();
    let _ = emulator.wait();
    assert!(emulators_of(&image, machine).is_empty());
}

/// Runs without QEMU: what `--hil-spawn=qemu` says when the emulator or the image is missing.
#[test]
fn a_missing_emulator_or_image_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let run = |variables: &[(&str, &str)]| {
        let mut command = Command::new(env!("CARGO_BIN_EXE_dfmav"));
        command
            .args([
                "run",
                &repo(PAPER),
                "--hil-spawn=qemu",
                "-q",
                "-o",
                "x.mcap",
            ])
            .current_dir(dir.path())
            .stdin(Stdio::null());
        for (name, value) in variables {
            command.env(name, value);
        }
        let out = command.output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let scenario = repo(PAPER);
    let (code, stderr) = run(&[
        ("DFMAV_FIRMWARE", &scenario),
        ("DFMAV_QEMU", "/nonexistent/qemu-system-arm"),
    ]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("/nonexistent/qemu-system-arm not found: run scripts/firmware-setup.sh"),
        "{stderr}"
    );
    let (code, stderr) = run(&[("DFMAV_FIRMWARE", "/nonexistent/image")]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("DFMAV_FIRMWARE=/nonexistent/image is not a file"),
        "{stderr}"
    );
    assert!(!dir.path().join("x.mcap").exists());
}
