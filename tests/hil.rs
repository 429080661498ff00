//! Hardware in the loop over real loopback links: the flight computer in a child process
//! (`dfmav fc`), driven in lockstep by `dfmav run --hil` / `--hil-spawn`. Every socket is on
//! 127.0.0.1, every wait is bounded.

use std::io::{BufRead as _, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

const PAPER: &str = "scenarios/paper_dock_undock.toml";

fn repo(path: &str) -> String {
    format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))
}

fn dfmav(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("the binary runs")
}

/// A standalone `dfmav fc` on a free loopback UDP port, killed when dropped.
struct Fc {
    child: Child,
    address: String,
    stderr: mpsc::Receiver<String>,
}

impl Fc {
    fn start(args: &[&str]) -> Self {
        Self::start_on("udp://127.0.0.1:0", args)
    }

    fn start_on(link: &str, args: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_dfmav"))
            .arg("fc")
            .arg(repo(PAPER))
            .args(["--link", link])
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (sender, stderr) = mpsc::channel();
        let pipe = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                let _ = sender.send(line);
            }
        });
        let line = stderr
            .recv_timeout(Duration::from_secs(20))
            .expect("dfmav fc listens");
        let address = line
            .strip_prefix("dfmav fc: listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {line}"))
            .to_owned();
        Self {
            child,
            address,
            stderr,
        }
    }

    fn socket(&self) -> SocketAddr {
        self.address
            .trim_start_matches("udp://")
            .trim_start_matches("tcp://")
            .parse()
            .unwrap()
    }

    /// Waits (bounded) for the process to exit; its code and stderr (every line: the reader
    /// thread is drained until the pipe closes, bounded too).
    fn wait(mut self) -> (Option<i32>, String) {
        let status = wait_bounded(&mut self.child, Duration::from_secs(20));
        let deadline = Instant::now() + Duration::from_secs(20);
        let mut text = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.stderr.recv_timeout(left) {
                Ok(line) => text.push(line),
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) => panic!("stderr still open after exit"),
            }
        }
        (status, text.join("\n"))
    }
}

impl Drop for Fc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn wait_bounded(child: &mut Child, limit: Duration) -> Option<i32> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Ok(Some(status)) = child.try_wait() {
            return status.code();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    panic!("process still running after {limit:?}");
}

fn summary_without_link(path: &Path) -> (serde_json::Value, serde_json::Value) {
    let mut summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let link = summary
        .as_object_mut()
        .unwrap()
        .remove("link")
        .unwrap_or(serde_json::Value::Null);
    (summary, link)
}

/// Every message of a log but those of `/dfmav/link`: (topic, log time, bytes).
fn messages_without_link(log: &[u8]) -> Vec<(String, u64, Vec<u8>)> {
    mcap::MessageStream::new(log)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic != "/dfmav/link")
        .map(|m| (m.channel.topic.clone(), m.log_time, m.data.to_vec()))
        .collect()
}

fn count_topic(log: &[u8], topic: &str) -> usize {
    mcap::MessageStream::new(log)
        .unwrap()
        .filter(|m| m.as_ref().unwrap().channel.topic == topic)
        .count()
}

#[test]
fn the_paper_scenario_over_udp_is_bit_identical_to_the_in_process_run_in_f64_and_f32() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo(PAPER);
    let mut logs = Vec::new();
    for precision in ["f64", "f32"] {
        let set = format!("run.controller_precision={precision}");
        let in_log = format!("in-{precision}.mcap");
        let in_json = format!("in-{precision}.json");
        let hil_log = format!("hil-{precision}.mcap");
        let hil_json = format!("hil-{precision}.json");
        let local = dfmav(
            &[
                "run",
                &scenario,
                "--set",
                &set,
                "-q",
                "-o",
                &in_log,
                "--summary-json",
                &in_json,
            ],
            dir.path(),
        );
        assert_eq!(local.status.code(), Some(0), "{local:?}");
        // The flight computer in a child process, over loopback UDP.
        let hil = dfmav(
            &[
                "run",
                &scenario,
                "--set",
                &set,
                "--hil-spawn",
                "-q",
                "-o",
                &hil_log,
                "--summary-json",
                &hil_json,
            ],
            dir.path(),
        );
        let stderr = String::from_utf8_lossy(&hil.stderr);
        assert_eq!(hil.status.code(), Some(0), "{stderr}");
        assert!(
            stderr.contains("session ended (") && stderr.contains("45002 evaluated"),
            "{stderr}"
        );
        // Events, final state, every logged command and reference: the same bytes.
        let a = std::fs::read(dir.path().join(&in_log)).unwrap();
        let b = std::fs::read(dir.path().join(&hil_log)).unwrap();
        assert!(a == b, "{precision}: the logs differ");
        assert_eq!(
            count_topic(&b, "/dfmav/link"),
            0,
            "a clean link logs nothing"
        );
        let (local, none) = summary_without_link(&dir.path().join(&in_json));
        let (remote, link) = summary_without_link(&dir.path().join(&hil_json));
        assert_eq!(local, remote, "{precision}");
        assert!(none.is_null());
        assert_eq!(remote["termination"], "mission_complete");
        // 45 001 ticks and the release interrupt, each answered once.
        assert_eq!(link["requests"], 45_002, "{link}");
        assert_eq!(link["answered"], 45_002);
        assert_eq!(link["precision"], precision);
        assert!(link["round_trip_p50_us"].as_f64().unwrap() > 0.0);
        logs.push(a);
    }
    assert!(
        logs[0] != logs[1],
        "the f32 controller is really another computation"
    );
}

/// `[sensors] kind = "imu"` over the link: the sensor frames carry the IMU samples and the
/// fixes, the estimator runs in `dfmav fc`, and its report comes back in the full telemetry:
/// the log (its `/dfmav/estimate` too) is the in-process run's, byte for byte, in f32.
#[test]
fn the_paper_scenario_with_the_imu_over_udp_is_bit_identical_to_the_in_process_f32_run() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo(PAPER);
    let common = [
        "run",
        scenario.as_str(),
        "--set",
        "run.controller_precision=f32",
        "--set",
        "sensors.kind=\"imu\"",
        "-q",
    ];
    let local = dfmav(&[&common[..], &["-o", "in.mcap"]].concat(), dir.path());
    assert_eq!(local.status.code(), Some(0), "{local:?}");
    let hil = dfmav(
        &[&common[..], &["--hil-spawn", "-o", "hil.mcap"]].concat(),
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&hil.stderr);
    assert_eq!(hil.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("45002 evaluated"), "{stderr}");
    let a = std::fs::read(dir.path().join("in.mcap")).unwrap();
    let b = std::fs::read(dir.path().join("hil.mcap")).unwrap();
    assert_eq!(count_topic(&b, "/dfmav/estimate"), 45_001);
    assert!(a == b, "the logs differ");
}

#[test]
fn a_flight_computer_for_another_plan_or_precision_is_refused_at_the_handshake() {
    // Without the upload (`--hil-no-upload`) a plan, parameters or a period that differ are
    // refused; a precision that differs is refused with or without it (the precision is the
    // flight computer's build, not its configuration).
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo(PAPER);
    for (fc_set, what, upload) in [
        ("plan.builtin=robust", "plan differs", false),
        (
            "run.controller_precision=f32",
            "controller precision differs",
            true,
        ),
        (
            "controller.limits.speed=40",
            "parameters, gains or limits differ",
            false,
        ),
    ] {
        let fc = Fc::start(&["--set", fc_set, "--idle-timeout", "1"]);
        let mut args = vec!["run", &scenario, "--hil", &fc.address, "--no-log", "-q"];
        if !upload {
            args.push("--hil-no-upload");
        }
        let run = dfmav(&args, dir.path());
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{fc_set}: {stderr}");
        assert!(stderr.contains("refused the handshake"), "{stderr}");
        assert!(stderr.contains(what), "{fc_set}: {stderr}");
        assert!(
            stderr.contains("plan hash 0x"),
            "both sides' hashes are shown: {stderr}"
        );
        if !upload {
            assert!(stderr.contains("not --hil-no-upload"), "{stderr}");
        }
        // The flight computer waits its idle timeout for an upload, then says why it stopped.
        let (code, fc_stderr) = fc.wait();
        assert_eq!(code, Some(2), "{fc_stderr}");
        assert!(fc_stderr.contains("refused a simulator"), "{fc_stderr}");
    }
}

/// One `dfmav fc`, started for the paper scenario, serves another scenario: the handshake's
/// refusal is mended by the configuration upload, and the run is the in-process one, byte for
/// byte (the summary's `link.upload` says what the upload cost).
#[test]
fn a_flight_computer_started_for_one_scenario_flies_another_after_its_upload() {
    for (scenario, precision) in [
        ("scenarios/robust_dock.toml", "f64"),
        ("scenarios/hover.toml", "f32"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let scenario = repo(scenario);
        let fc = Fc::start(&["--set", &format!("run.controller_precision={precision}")]);
        let common = [
            "run",
            scenario.as_str(),
            "--set",
            &format!("run.controller_precision={precision}"),
            "-q",
        ];
        let local = dfmav(
            &[&common[..], &["-o", "in.mcap", "--summary-json", "in.json"]].concat(),
            dir.path(),
        );
        let hil = dfmav(
            &[
                &common[..],
                &[
                    "--hil",
                    &fc.address,
                    "-o",
                    "hil.mcap",
                    "--summary-json",
                    "hil.json",
                ],
            ]
            .concat(),
            dir.path(),
        );
        let stderr = String::from_utf8_lossy(&hil.stderr);
        assert!(matches!(local.status.code(), Some(0 | 3)), "{local:?}");
        assert_eq!(hil.status.code(), local.status.code(), "{stderr}");
        let a = std::fs::read(dir.path().join("in.mcap")).unwrap();
        let b = std::fs::read(dir.path().join("hil.mcap")).unwrap();
        assert!(a == b, "{scenario}: the logs differ");
        let (local, _) = summary_without_link(&dir.path().join("in.json"));
        let (remote, link) = summary_without_link(&dir.path().join("hil.json"));
        assert_eq!(local, remote, "{scenario}");
        let upload = &link["upload"];
        assert!(upload["records"].as_u64().unwrap() >= 4, "{link}");
        assert!(upload["bytes"].as_u64().unwrap() > 300, "{link}");
        assert!(upload["seconds"].as_f64().unwrap() > 0.0, "{link}");
        let (code, fc_stderr) = fc.wait();
        assert_eq!(code, Some(0), "{fc_stderr}");
        assert!(
            fc_stderr.contains("flying an uploaded configuration"),
            "{fc_stderr}"
        );
    }
}

/// `dfmav param` against an idle `dfmav fc`: list, get, set; a set changes the hash the next
/// handshake compares; a refused value and an unknown name are exit 2, with the reason.
#[test]
fn parameters_of_an_idle_flight_computer_are_listed_read_and_set() {
    let dir = tempfile::tempdir().unwrap();
    let fc = Fc::start(&["--idle-timeout", "2"]);
    let param = |args: &[&str]| {
        let out = dfmav(&[&["param"][..], args].concat(), dir.path());
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, list, stderr) = param(&["list", &fc.address]);
    assert_eq!(code, Some(0), "{stderr}");
    let lines: Vec<&str> = list.lines().collect();
    assert_eq!(lines.len(), 46, "{list}");
    assert_eq!(lines[0], "params.mass = 1.5", "{list}");
    assert!(lines.contains(&"limits.speed = 50"), "{list}");
    assert!(
        lines[45].starts_with("45 parameters (f64), parameter hash 0x"),
        "{list}"
    );
    let (code, out, _) = param(&["get", &fc.address, "limits.speed"]);
    assert_eq!((code, out.trim()), (Some(0), "limits.speed = 50"));
    let (code, out, stderr) = param(&["set", &fc.address, "limits.speed", "40"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        out.starts_with("limits.speed: 50 -> 40; parameter hash 0x"),
        "{out}"
    );
    let (code, _, stderr) = param(&["set", &fc.address, "params.mass", "-1"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("refused params.mass = -1: params.mass: must be greater than 0"),
        "{stderr}"
    );
    let (code, _, stderr) = param(&["get", &fc.address, "params.nope"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("no parameter \"params.nope\""), "{stderr}");
    // The set is what the next handshake sees: the paper scenario's configuration is refused
    // without the upload, and the one with the set value flies.
    let run = dfmav(
        &[
            "run",
            &repo(PAPER),
            "--hil",
            &fc.address,
            "--hil-no-upload",
            "--no-log",
            "-q",
        ],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("parameters, gains or limits differ"),
        "{stderr}"
    );
    let run = dfmav(
        &[
            "run",
            &repo(PAPER),
            "--set",
            "controller.limits.speed=40",
            "--set",
            "run.duration=1",
            "--hil",
            &fc.address,
            "--hil-no-upload",
            "--no-log",
            "-q",
        ],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(3), "{stderr}");
    let (code, fc_stderr) = fc.wait();
    assert_eq!(code, Some(0), "{fc_stderr}");
    assert!(
        fc_stderr.contains("dfmav fc: a parameter was set"),
        "{fc_stderr}"
    );
}

/// An upload abandoned after its first record (a Hello ends it) leaves `dfmav fc` flying
/// nothing: a run without the upload is refused and told why, a run with it mends it.
#[test]
fn an_abandoned_upload_is_not_flown_and_the_next_upload_mends_it() {
    use dfmav_link::upload::{RECORD_MAX, write_record};
    use dfmav_link::{Frame, UploadMessage, encode};
    let dir = tempfile::tempdir().unwrap();
    let fc = Fc::start(&["--idle-timeout", "5"]);
    // Record 0 of another scenario's configuration, from another simulator (session 41).
    let other = dfmav_scenario::load(repo("scenarios/robust_dock.toml").as_ref())
        .unwrap()
        .config
        .controller_config();
    let mut body = [0_u8; RECORD_MAX];
    let len = write_record(&other, 0, &mut body).unwrap();
    let message = UploadMessage {
        session: 41,
        index: 0,
        count: u8::try_from(dfmav_link::upload::record_count(&other)).unwrap(),
        len: u8::try_from(len).unwrap(),
        body,
    };
    let mut wire = [0_u8; dfmav_link::MAX_WIRE_LEN];
    let n = encode(&Frame::<f64>::Upload(message), &mut wire).unwrap();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    socket.send_to(&wire[..n], fc.socket()).unwrap();
    let mut answer = [0_u8; 1024];
    let got = socket.recv(&mut answer).unwrap();
    let ack = dfmav_link::decode::<f64>(&answer[..got]);
    assert!(
        matches!(ack, Ok(Frame::UploadAck(a)) if a.session == 41 && a.status == dfmav_link::UploadStatus::Stored),
        "{ack:?}"
    );
    let run = |extra: &[&str]| {
        let out = dfmav(
            &[
                &[
                    "run",
                    &repo(PAPER),
                    "--set",
                    "run.duration=1",
                    "--hil",
                    &fc.address,
                ][..],
                extra,
                &["--no-log", "-q"][..],
            ]
            .concat(),
            dir.path(),
        );
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    // The paper run's Hello ends that upload; its hashes are the flight computer's, which
    // refuses it all the same.
    let (code, stderr) = run(&["--hil-no-upload"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("it flies no configuration until a whole upload validates"),
        "{stderr}"
    );
    let (code, stderr) = run(&[]);
    assert_eq!(code, Some(3), "{stderr}");
    let (code, fc_stderr) = fc.wait();
    assert_eq!(code, Some(0), "{fc_stderr}");
    assert!(
        fc_stderr.contains("no configuration is flown until a whole upload validates"),
        "{fc_stderr}"
    );
}

#[test]
fn nothing_listening_is_a_clear_error_within_the_handshake_timeout() {
    let dir = tempfile::tempdir().unwrap();
    // A bound socket that never answers.
    let silent = UdpSocket::bind("127.0.0.1:0").unwrap();
    let address = format!("udp://{}", silent.local_addr().unwrap());
    let start = Instant::now();
    let run = dfmav(
        &["run", &repo(PAPER), "--hil", &address, "--no-log", "-q"],
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no answer to the handshake"), "{stderr}");
    assert!(start.elapsed() < Duration::from_secs(30));
    let bad = dfmav(
        &["run", &repo(PAPER), "--hil", "udp://127.0.0.1", "--no-log"],
        dir.path(),
    );
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("expected udp://HOST:PORT"));
    let stray = dfmav(
        &["run", &repo(PAPER), "--hil-retries", "3", "--no-log"],
        dir.path(),
    );
    assert_eq!(stray.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&stray.stderr).contains("need a link"));
}

#[test]
fn killing_the_flight_computer_mid_run_ends_link_lost_with_a_valid_log() {
    let dir = tempfile::tempdir().unwrap();
    let fc = Fc::start(&[]);
    let mut run = Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args([
            "run",
            &repo(PAPER),
            "--set",
            "run.duration=1000",
            "--hil",
            &fc.address,
            "-q",
            "-o",
            "run.mcap",
            "--summary-json",
            "run.json",
        ])
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    drop(fc); // SIGKILL, mid-run: 1000 s take far longer than 0.7 s
    let code = wait_bounded(&mut run, Duration::from_secs(30));
    assert_eq!(code, Some(1));
    let (summary, link) = summary_without_link(&dir.path().join("run.json"));
    assert_eq!(summary["termination"], "link_lost", "{summary}");
    let end = summary["end_time"].as_f64().unwrap();
    assert!(end > 0.0 && end < 1000.0);
    assert!(link["answered"].as_u64().unwrap() > 0);
    // The log is finished, indexed and ends with the termination.
    let log = std::fs::read(dir.path().join("run.failed.mcap")).unwrap();
    assert!(mcap::Summary::read(&log).unwrap().is_some(), "indexed");
    let events = mcap::MessageStream::new(&log)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/dfmav/events")
        .last()
        .unwrap();
    assert!(String::from_utf8_lossy(&events.data).contains("link_lost"));
    assert!(!dir.path().join("run.mcap").exists());
}

/// A seeded loopback relay between the simulator and the flight computer that drops,
/// duplicates and corrupts a fraction of the datagrams each way, and after `blackhole_after`
/// datagrams (if set) drops everything.
struct Relay {
    address: SocketAddr,
    stop: Arc<AtomicBool>,
    forwarded: Arc<AtomicU64>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

#[derive(Default)]
struct Faults {
    drop: f64,
    duplicate: f64,
    corrupt: f64,
    blackhole_after: Option<u64>,
    /// After a datagram, also send one recorded earlier in the same direction.
    replay: f64,
    /// Instead of a datagram, send it with one payload bit flipped and its CRC mended (a
    /// forger on the path).
    forge: f64,
}

/// `datagram` with one bit of its payload flipped and the CRC before its signature mended.
fn forged(datagram: &[u8], bit: usize) -> Vec<u8> {
    let wire = datagram.strip_suffix(&[0]).unwrap_or(datagram);
    let mut raw = vec![0_u8; wire.len()];
    let Ok(report) = cobs::decode(wire, &mut raw) else {
        return datagram.to_vec();
    };
    raw.truncate(report.frame_size());
    let signed = raw.get(2).is_some_and(|k| k & dfmav_link::SIGNED != 0);
    let crc_end = raw.len() - if signed { dfmav_link::SIGNATURE_LEN } else { 0 };
    if crc_end < 12 {
        return datagram.to_vec();
    }
    // Past the header, before the CRC.
    let at = 4 + bit % (crc_end - 8);
    raw[at] ^= 1 << (bit % 8);
    let crc = crc32fast::hash(&raw[..crc_end - 4]);
    raw[crc_end - 4..crc_end].copy_from_slice(&crc.to_le_bytes());
    let mut out = vec![0_u8; raw.len() + raw.len() / 254 + 2];
    let n = cobs::encode(&raw, &mut out);
    out.truncate(n);
    out.push(0);
    out
}

impl Relay {
    fn start(fc: SocketAddr, faults: Faults, seed: u64) -> Self {
        let front = UdpSocket::bind("127.0.0.1:0").unwrap();
        let back = UdpSocket::bind("127.0.0.1:0").unwrap();
        back.connect(fc).unwrap();
        for s in [&front, &back] {
            s.set_read_timeout(Some(Duration::from_millis(5))).unwrap();
        }
        let address = front.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let forwarded = Arc::new(AtomicU64::new(0));
        let client: Arc<Mutex<Option<SocketAddr>>> = Arc::default();
        let faults = Arc::new(faults);
        let mut threads = Vec::new();
        for direction in 0..2_u64 {
            let (front, back) = (front.try_clone().unwrap(), back.try_clone().unwrap());
            let (stop, forwarded, client, faults) = (
                Arc::clone(&stop),
                Arc::clone(&forwarded),
                Arc::clone(&client),
                Arc::clone(&faults),
            );
            threads.push(std::thread::spawn(move || {
                let mut state = seed ^ (direction + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                let mut uniform = move || {
                    // xorshift64*
                    state ^= state >> 12;
                    state ^= state << 25;
                    state ^= state >> 27;
                    (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1_u64 << 53) as f64
                };
                let mut buffer = [0_u8; 2048];
                let mut recorded: Vec<Vec<u8>> = Vec::new();
                while !stop.load(Ordering::Relaxed) {
                    let received = if direction == 0 {
                        front.recv_from(&mut buffer).map(|(n, from)| {
                            *client.lock().unwrap() = Some(from);
                            n
                        })
                    } else {
                        back.recv(&mut buffer)
                    };
                    let Ok(n) = received else { continue };
                    let count = forwarded.fetch_add(1, Ordering::Relaxed);
                    if faults.blackhole_after.is_some_and(|after| count >= after) {
                        continue;
                    }
                    let mut datagram = buffer[..n].to_vec();
                    let roll = uniform();
                    if roll < faults.drop {
                        continue;
                    }
                    let copies = if roll < faults.drop + faults.duplicate {
                        2
                    } else {
                        1
                    };
                    if uniform() < faults.corrupt {
                        let at = (uniform() * n as f64) as usize % n;
                        datagram[at] ^= 1 << ((uniform() * 8.0) as u32 % 8);
                    }
                    if faults.forge > 0.0 || faults.replay > 0.0 {
                        recorded.push(datagram.clone());
                    }
                    let mut sends = vec![datagram; copies];
                    if uniform() < faults.forge {
                        sends[0] = forged(&sends[0], (uniform() * 4096.0) as usize);
                    }
                    if uniform() < faults.replay {
                        let old = (uniform() * recorded.len() as f64) as usize % recorded.len();
                        sends.push(recorded[old].clone());
                    }
                    for datagram in &sends {
                        if direction == 0 {
                            let _ = back.send(datagram);
                        } else if let Some(to) = *client.lock().unwrap() {
                            let _ = front.send_to(datagram, to);
                        }
                    }
                }
            }));
        }
        Self {
            address,
            stop,
            forwarded,
            threads,
        }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

/// What a run through a [`Relay`] left.
struct Relayed {
    /// The summary's `link` object.
    link: serde_json::Value,
    /// The run's log.
    log: Vec<u8>,
    /// `dfmav fc`'s standard error.
    fc_stderr: String,
    /// Datagrams the relay forwarded.
    forwarded: u64,
}

/// The paper scenario for `duration` through `dfmav fc` (with `fc_args`) behind a relay with
/// `faults`, with `--hil-timeout 5 --hil-retries 100` (plenty, so that a loaded machine's stall
/// of one answer is retried, not fatal) and `extra`. Checks that the run succeeds with the
/// clean in-process run's summary and every message but `/dfmav/link`.
fn through_relay(
    duration: &str,
    fc_args: &[&str],
    faults: Faults,
    seed: u64,
    extra: &[&str],
) -> Relayed {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo(PAPER);
    let local = dfmav(
        &[
            "run",
            &scenario,
            "--set",
            duration,
            "-q",
            "-o",
            "in.mcap",
            "--summary-json",
            "in.json",
        ],
        dir.path(),
    );
    assert_eq!(local.status.code(), Some(3));
    let fc = Fc::start(fc_args);
    let relay = Relay::start(fc.socket(), faults, seed);
    let address = format!("udp://{}", relay.address);
    let hil = dfmav(
        &[
            &[
                "run",
                &scenario,
                "--set",
                duration,
                "--hil",
                &address,
                "--hil-timeout",
                "5",
                "--hil-retries",
                "100",
                "-q",
                "-o",
                "hil.mcap",
                "--summary-json",
                "hil.json",
            ][..],
            extra,
        ]
        .concat(),
        dir.path(),
    );
    let stderr = String::from_utf8_lossy(&hil.stderr);
    assert_eq!(hil.status.code(), Some(3), "{stderr}");
    let forwarded = relay.forwarded.load(Ordering::Relaxed);
    drop(relay);
    let (code, fc_stderr) = fc.wait();
    assert_eq!(code, Some(0), "{fc_stderr}");
    let (local, _) = summary_without_link(&dir.path().join("in.json"));
    let (remote, link) = summary_without_link(&dir.path().join("hil.json"));
    assert_eq!(local, remote, "identical to the clean run");
    let a = std::fs::read(dir.path().join("in.mcap")).unwrap();
    let log = std::fs::read(dir.path().join("hil.mcap")).unwrap();
    assert!(
        messages_without_link(&a) == messages_without_link(&log),
        "every other message identical"
    );
    Relayed {
        link,
        log,
        fc_stderr,
        forwarded,
    }
}

#[test]
fn a_lossy_link_gives_the_clean_run_after_retries_and_counts_every_fault() {
    // Past the first impact (14.9 s) and the recovery.
    let run = through_relay(
        "run.duration=17",
        &[],
        Faults {
            drop: 0.01,
            duplicate: 0.01,
            corrupt: 0.01,
            ..Faults::default()
        },
        20_261_216,
        &[],
    );
    let link = &run.link;
    let count = |key: &str| link[key].as_u64().unwrap();
    eprintln!("lossy link: {link}");
    assert!(count("retries") > 0, "{link}");
    assert!(count("corrupted") > 0, "{link}");
    assert!(count("stale") > 0, "{link}");
    assert_eq!(count("answered"), count("requests"));
    // Every fault the client noticed is one message on /dfmav/link.
    let noticed = count("retries") + count("corrupted") + count("stale") + count("unexpected");
    assert_eq!(count_topic(&run.log, "/dfmav/link") as u64, noticed);
    assert!(run.forwarded > 2 * count("requests"));
}

#[test]
fn a_link_that_goes_silent_ends_link_timeout_with_a_valid_log() {
    let dir = tempfile::tempdir().unwrap();
    let fc = Fc::start(&[]);
    let relay = Relay::start(
        fc.socket(),
        Faults {
            drop: 0.0,
            duplicate: 0.0,
            corrupt: 0.0,
            blackhole_after: Some(3000),
            ..Faults::default()
        },
        1,
    );
    let address = format!("udp://{}", relay.address);
    let start = Instant::now();
    let hil = dfmav(
        &[
            "run",
            &repo(PAPER),
            "--hil",
            &address,
            "--hil-timeout",
            "100",
            "--hil-retries",
            "3",
            "-q",
            "-o",
            "hil.mcap",
            "--summary-json",
            "hil.json",
        ],
        dir.path(),
    );
    assert_eq!(hil.status.code(), Some(1));
    assert!(start.elapsed() < Duration::from_secs(30));
    let (summary, link) = summary_without_link(&dir.path().join("hil.json"));
    assert_eq!(summary["termination"], "link_timeout");
    // The last request was retried 3 times before the run gave up; a slow answer earlier (a
    // loaded machine) may have cost a retry too, and is counted and logged like the others.
    let count = |key: &str| link[key].as_u64().unwrap();
    assert!(count("retries") >= 3, "{link}");
    assert_eq!(count("answered") + 1, count("requests"), "{link}");
    let log = std::fs::read(dir.path().join("hil.failed.mcap")).unwrap();
    assert!(mcap::Summary::read(&log).unwrap().is_some());
    let noticed = count("retries") + count("corrupted") + count("stale") + count("unexpected");
    assert_eq!(count_topic(&log, "/dfmav/link") as u64, noticed);
    let stdout = String::from_utf8_lossy(&hil.stdout);
    assert!(
        stdout.contains(&format!("{} retries", count("retries"))),
        "{stdout}"
    );
}

/// Two pseudo-terminal pairs joined master to master by a thread per direction: the two slave
/// paths behave like the two ends of a null-modem cable.
#[cfg(unix)]
struct NullModem {
    paths: (String, String),
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

#[cfg(unix)]
impl NullModem {
    fn new() -> Self {
        use serialport::{SerialPort as _, TTYPort};
        use std::io::{Read as _, Write as _};
        let (mut master_a, slave_a) = TTYPort::pair().unwrap();
        let (mut master_b, slave_b) = TTYPort::pair().unwrap();
        let paths = (slave_a.name().unwrap(), slave_b.name().unwrap());
        // Closed here so that `dfmav` can open (and lock) them by path; the pairs live on
        // with their masters.
        drop((slave_a, slave_b));
        master_a.set_timeout(Duration::from_millis(5)).unwrap();
        master_b.set_timeout(Duration::from_millis(5)).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let pairs = [
            (
                master_a.try_clone_native().unwrap(),
                master_b.try_clone_native().unwrap(),
            ),
            (master_b, master_a),
        ];
        let threads = pairs
            .into_iter()
            .map(|(mut from, mut to)| {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || {
                    let mut buffer = [0_u8; 4096];
                    while !stop.load(Ordering::Relaxed) {
                        match from.read(&mut buffer) {
                            Ok(n) if n > 0 => {
                                let _ = to.write_all(&buffer[..n]);
                            }
                            // No slave open yet (EIO), or a timeout.
                            _ => std::thread::sleep(Duration::from_micros(200)),
                        }
                    }
                })
            })
            .collect();
        Self {
            paths,
            stop,
            threads,
        }
    }
}

#[cfg(unix)]
impl Drop for NullModem {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

#[cfg(unix)]
#[test]
fn a_serial_link_through_a_pty_null_modem_gives_the_in_process_run() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo(PAPER);
    let duration = "run.duration=3";
    let local = dfmav(
        &[
            "run",
            &scenario,
            "--set",
            duration,
            "-q",
            "-o",
            "in.mcap",
            "--summary-json",
            "in.json",
        ],
        dir.path(),
    );
    assert_eq!(local.status.code(), Some(3));
    let cable = NullModem::new();
    let mut fc = Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args([
            "fc",
            &scenario,
            "--set",
            duration,
            "--idle-timeout",
            "20",
            "--link",
        ])
        .arg(format!("serial:{}@921600", cable.paths.0))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let hil = dfmav(
        &[
            "run",
            &scenario,
            "--set",
            duration,
            "--hil",
            &format!("serial:{}@921600", cable.paths.1),
            "-q",
            "-o",
            "hil.mcap",
            "--summary-json",
            "hil.json",
        ],
        dir.path(),
    );
    assert_eq!(
        hil.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&hil.stderr)
    );
    let code = wait_bounded(&mut fc, Duration::from_secs(20));
    let mut fc_stderr = String::new();
    std::io::Read::read_to_string(&mut fc.stderr.take().unwrap(), &mut fc_stderr).unwrap();
    assert_eq!(code, Some(0), "{fc_stderr}");
    let (local, _) = summary_without_link(&dir.path().join("in.json"));
    let (remote, link) = summary_without_link(&dir.path().join("hil.json"));
    assert_eq!(local, remote);
    assert_eq!(link["requests"], 3001, "{link}");
    let a = std::fs::read(dir.path().join("in.mcap")).unwrap();
    let b = std::fs::read(dir.path().join("hil.mcap")).unwrap();
    assert!(messages_without_link(&a) == messages_without_link(&b));
}

#[test]
fn the_short_actuator_frame_flies_the_same_run_with_the_same_events() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo(PAPER);
    let local = dfmav(
        &[
            "run",
            &scenario,
            "-q",
            "-o",
            "in.mcap",
            "--summary-json",
            "in.json",
        ],
        dir.path(),
    );
    assert_eq!(local.status.code(), Some(0));
    let hil = dfmav(
        &[
            "run",
            &scenario,
            "--hil-spawn",
            "--hil-short",
            "-q",
            "-o",
            "hil.mcap",
            "--summary-json",
            "hil.json",
        ],
        dir.path(),
    );
    assert_eq!(
        hil.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&hil.stderr)
    );
    let (local, _) = summary_without_link(&dir.path().join("in.json"));
    let (remote, _) = summary_without_link(&dir.path().join("hil.json"));
    for key in [
        "impacts",
        "releases",
        "mode_switches",
        "faults",
        "final_state",
        "termination",
        "end_time",
    ] {
        assert_eq!(local[key], remote[key], "{key}");
    }
    // The tracking errors are not on the wire: zero in the short frame's log.
    assert!(
        remote["phases"][1]["max_error_x"] == 0.0,
        "{}",
        remote["phases"]
    );
    assert!(local["phases"][1]["max_error_x"].as_f64().unwrap() > 0.0);
    let events = |file: &str| -> Vec<Vec<u8>> {
        let log = std::fs::read(dir.path().join(file)).unwrap();
        mcap::MessageStream::new(&log)
            .unwrap()
            .map(|m| m.unwrap())
            .filter(|m| m.channel.topic == "/dfmav/events")
            .map(|m| m.data.to_vec())
            .collect()
    };
    assert_eq!(events("in.mcap"), events("hil.mcap"));
}

/// Frames a stranger on the machine can make: every kind, for the paper scenario's own
/// configuration (so its `Hello` would be accepted by an idle flight computer), with sessions
/// it picks itself.
fn stranger_frames() -> Vec<Vec<u8>> {
    use dfmav_link::{Frame, Hello, Precision, SensorMessage, encode, parameter_hash, plan_hash};
    let scenario = dfmav_scenario::load(repo(PAPER).as_ref()).unwrap();
    let config = scenario.config.controller_config();
    let wire = |frame: &Frame<f64>| {
        let mut out = [0_u8; dfmav_link::MAX_WIRE_LEN];
        let len = encode(frame, &mut out).unwrap();
        out[..len].to_vec()
    };
    let hello = |session, plan_hash| Hello {
        precision: Precision::F64,
        session,
        period_nanos: config.period_nanos,
        plan_hash,
        parameter_hash: parameter_hash(&config),
        telemetry: true,
    };
    let good = hello(7, plan_hash(&config.plan));
    let mut frames = vec![
        wire(&Frame::Hello(good)),
        wire(&Frame::Hello(hello(8, 1))),
        wire(&Frame::Bye { session: 7 }),
        vec![0x01],
        vec![0x00],
    ];
    // A Hello of another protocol version, with a valid CRC.
    let mut raw = [0_u8; dfmav_link::MAX_FRAME_LEN];
    let len = Frame::<f64>::Hello(good).write_raw(&mut raw).unwrap();
    raw[1] = dfmav_link::VERSION + 1;
    let crc = crc32fast::hash(&raw[..len - 4]);
    raw[len - 4..len].copy_from_slice(&crc.to_le_bytes());
    let mut stuffed = vec![0_u8; dfmav_link::MAX_WIRE_LEN];
    let n = cobs::encode(&raw[..len], &mut stuffed);
    stuffed.truncate(n);
    stuffed.push(0);
    frames.push(stuffed);
    // An upload's first record (the hover plan's) and a parameter set: a stranger must not
    // reconfigure the flight computer in the middle of a session.
    let hover = dfmav_scenario::load(repo("scenarios/hover.toml").as_ref()).unwrap();
    let hover = hover.config.controller_config();
    let mut body = [0_u8; dfmav_link::upload::RECORD_MAX];
    let len = dfmav_link::upload::write_record(&hover, 0, &mut body).unwrap();
    frames.push(wire(&Frame::Upload(dfmav_link::UploadMessage {
        session: 7,
        index: 0,
        count: u8::try_from(dfmav_link::upload::record_count(&hover)).unwrap(),
        len: u8::try_from(len).unwrap(),
        body,
    })));
    let mut name = dfmav_link::Text::new();
    name.push("params.mass");
    frames.push(wire(&Frame::Param(dfmav_link::ParamRequest {
        session: 7,
        op: dfmav_link::ParamOp::Set,
        index: 0,
        value: 1.0,
        name,
    })));
    // Forged sensor frames for the first counters, NaN and shifted, under guessed sessions.
    for counter in 0..50 {
        for (session, x) in [(7, f64::NAN), (counter, 3.0)] {
            let mut frame = dfmav_control::SensorFrame::<f64> {
                time_nanos: i64::from(counter) * 1_000_000,
                ..Default::default()
            };
            frame.state.x = x;
            frame.state.z = 2.8;
            frames.push(wire(&Frame::Sensor(SensorMessage {
                session,
                counter,
                interrupt: false,
                frame,
            })));
        }
    }
    frames
}

/// Sends `frames` round and round to `target` from another socket until `stop`, `pause`
/// between two, and reports how many it sent and how many answers came back.
fn harass(
    target: SocketAddr,
    frames: Vec<Vec<u8>>,
    pause: Duration,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<(u64, u64)> {
    std::thread::spawn(move || {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.set_nonblocking(true).unwrap();
        let (mut sent, mut answers) = (0_u64, 0_u64);
        let mut buffer = [0_u8; 1024];
        while !stop.load(Ordering::Relaxed) {
            for frame in &frames {
                let _ = socket.send_to(frame, target);
                sent += 1;
                std::thread::sleep(pause);
                if socket.recv(&mut buffer).is_ok() {
                    answers += 1;
                }
            }
        }
        (sent, answers)
    })
}

#[test]
fn a_stranger_on_the_machine_cannot_kill_take_over_or_steer_a_udp_session() {
    // Issue 18, item 1: while a run is in progress, a stranger sends the flight computer a
    // valid Hello (take over), a refused one and one of another version, Byes (kill), forged
    // NaN and shifted sensor frames for the first counters (steer), and stray bytes. The run
    // must be the in-process one, and the stranger must get no answer.
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo(PAPER);
    let local = dfmav(
        &[
            "run",
            &scenario,
            "--set",
            "run.duration=10.0",
            "-q",
            "-o",
            "in.mcap",
        ],
        dir.path(),
    );
    assert_eq!(local.status.code(), Some(3), "{local:?}");
    let fc = Fc::start(&[]);
    let run = Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args([
            "run",
            &scenario,
            "--set",
            "run.duration=10.0",
            "--hil",
            &fc.address,
            "-q",
        ])
        .args(["-o", "hil.mcap", "--summary-json", "hil.json"])
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The session opens within milliseconds; a stranger faster than the simulator to an idle
    // flight computer is the simulator as far as anyone can tell.
    std::thread::sleep(Duration::from_millis(100));
    let stop = Arc::new(AtomicBool::new(false));
    let stranger = harass(
        fc.socket(),
        stranger_frames(),
        Duration::from_micros(20),
        Arc::clone(&stop),
    );
    let hil = run.wait_with_output().unwrap();
    stop.store(true, Ordering::Relaxed);
    let (sent, answers) = stranger.join().unwrap();
    let (code, stderr) = fc.wait();
    assert_eq!(
        hil.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&hil.stderr)
    );
    assert_eq!(code, Some(0), "{stderr}");
    let a = std::fs::read(dir.path().join("in.mcap")).unwrap();
    let b = std::fs::read(dir.path().join("hil.mcap")).unwrap();
    assert!(
        messages_without_link(&a) == messages_without_link(&b),
        "the stranger steered the run"
    );
    let (_, link) = summary_without_link(&dir.path().join("hil.json"));
    assert_eq!(link["foreign"], 0, "{link}");
    assert!(sent > 1000, "the stranger sent only {sent} frames");
    assert_eq!(answers, 0, "the stranger was answered");
    assert!(stderr.contains("datagrams from other peers"), "{stderr}");
    assert!(
        fc_count(&stderr, " datagrams from other peers") > 100,
        "{stderr}"
    );
}

#[test]
fn a_trickle_of_noise_does_not_defeat_the_idle_timeout_and_durations_have_ranges() {
    let fc = Fc::start(&["--idle-timeout", "2"]);
    let target = fc.socket();
    let start = Instant::now();
    let stop = Arc::new(AtomicBool::new(false));
    let trickle = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
            while !stop.load(Ordering::Relaxed) {
                let _ = socket.send_to(&[0x00], target);
                std::thread::sleep(Duration::from_millis(300));
            }
        })
    };
    let (code, stderr) = fc.wait();
    stop.store(true, Ordering::Relaxed);
    trickle.join().unwrap();
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("no frame from the simulator for 2 s"),
        "{stderr}"
    );
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "{:?}",
        start.elapsed()
    );
    // Durations out of range are refused (exit 2), never a panic.
    let dir = tempfile::tempdir().unwrap();
    for bad in ["1e20", "-1", "nan", "inf", "86401"] {
        let out = dfmav(
            &[
                "fc",
                &repo(PAPER),
                "--link",
                "udp://127.0.0.1:0",
                "--idle-timeout",
                bad,
            ],
            dir.path(),
        );
        assert_eq!(
            out.status.code(),
            Some(2),
            "{bad}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn a_silent_tcp_client_does_not_hold_the_only_slot() {
    let fc = Fc::start_on("tcp://127.0.0.1:0", &[]);
    let silent = std::net::TcpStream::connect(fc.socket()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let hil = dfmav(
        &[
            "run",
            &repo(PAPER),
            "--set",
            "run.duration=1.0",
            "--hil",
            &fc.address,
            "-q",
            "--no-log",
        ],
        dir.path(),
    );
    drop(silent);
    let (code, stderr) = fc.wait();
    assert_eq!(
        hil.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&hil.stderr)
    );
    assert_eq!(code, Some(0), "{stderr}");
}

#[test]
fn a_stray_datagram_before_a_frame_does_not_spoil_it() {
    // A 0x01 datagram from a stranger every millisecond, between the simulator's frames: each
    // datagram is parsed on its own (and the stranger's are dropped once the session opens),
    // so no frame is corrupted and no request needs a retry. (A flood that fills the socket's
    // receive buffer loses datagrams in the kernel; the retry policy covers that.)
    let fc = Fc::start(&[]);
    let stop = Arc::new(AtomicBool::new(false));
    let stranger = harass(
        fc.socket(),
        vec![vec![0x01]],
        Duration::from_millis(1),
        Arc::clone(&stop),
    );
    let dir = tempfile::tempdir().unwrap();
    let hil = dfmav(
        &[
            "run",
            &repo(PAPER),
            "--set",
            "run.duration=1.0",
            "--hil",
            &fc.address,
            "--hil-timeout",
            "2000",
            "-q",
            "--no-log",
            "--summary-json",
            "s.json",
        ],
        dir.path(),
    );
    stop.store(true, Ordering::Relaxed);
    stranger.join().unwrap();
    let (code, stderr) = fc.wait();
    assert_eq!(
        hil.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&hil.stderr)
    );
    assert_eq!(code, Some(0), "{stderr}");
    let (_, link) = summary_without_link(&dir.path().join("s.json"));
    assert_eq!(
        (link["retries"].as_u64(), link["corrupted"].as_u64()),
        (Some(0), Some(0)),
        "{link}"
    );
}

/// The processes whose parent is `pid` (from `/proc`).
fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(child) = entry
            .file_name()
            .to_str()
            .and_then(|n| n.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else {
            continue;
        };
        // `pid (comm) state ppid ...`; comm may hold spaces, so split after the last ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(pid) {
            out.push(child);
        }
    }
    out
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        !stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z'))
    })
}

#[test]
fn a_spawned_flight_computer_dies_with_a_sigkilled_simulator() {
    // Issue 18, item 13: SIGKILL leaves no handler to reap the child; the kernel's
    // parent-death signal does.
    let dir = tempfile::tempdir().unwrap();
    let mut run = Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(["run", &repo(PAPER), "--hil-spawn", "-q", "--no-log"])
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let fc = loop {
        if let Some(&child) = children_of(run.id()).first() {
            break child;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no child spawned"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(300));
    run.kill().unwrap();
    run.wait().unwrap();
    let killed = Instant::now();
    while alive(fc) {
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "the spawned dfmav fc ({fc}) outlived its killed parent"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn link_arguments_a_user_got_wrong_exit_2() {
    // Issue 18, item 16: invalid input, not a failed link.
    let dir = tempfile::tempdir().unwrap();
    for args in [
        &["--hil", "stdio"][..],
        &["--hil-spawn=bogus"],
        &["--hil", "udp://127.0.0.1"],
        &["--hil-spawn", "--hil-timeout", "0"],
    ] {
        let out = dfmav(
            &[&["run", &repo(PAPER), "-q", "--no-log"][..], args].concat(),
            dir.path(),
        );
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// A private key file in `dir`.
fn key_file(dir: &Path, name: &str, hex: &str) -> String {
    use std::os::unix::fs::PermissionsExt as _;
    let path = dir.join(name);
    std::fs::write(&path, format!("{hex}\n")).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    path.display().to_string()
}

/// A count from `dfmav fc`'s session line: `N LABEL`.
fn fc_count(stderr: &str, label: &str) -> u64 {
    stderr
        .split(", ")
        .flat_map(|part| part.split(": "))
        .find_map(|part| part.strip_suffix(label))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no `{label}` in {stderr}"))
}

#[test]
fn a_signed_link_flies_the_in_process_run_through_a_forger_and_a_replayer_on_the_path() {
    // Issue 18: a keyed MAC over every frame with a timestamp against replay. A relay between
    // the simulator and the flight computer (where an attacker on a network sits) replays
    // recorded frames both ways and forges frames (a flipped bit, the CRC mended). Nothing it
    // does reaches the controller or the run: the run is the in-process one.
    let dir = tempfile::tempdir().unwrap();
    let key = key_file(dir.path(), "link.key", "5be1d0c3a7f24e9b8c61302fd4a5e7b9");
    let run = through_relay(
        "run.duration=16",
        &["--key-file", &key],
        Faults {
            replay: 0.02,
            forge: 0.02,
            ..Faults::default()
        },
        20_261_218,
        &["--hil-key-file", &key],
    );
    let (link, fc_stderr) = (&run.link, &run.fc_stderr);
    eprintln!("signed link through a forger: {link}\n{fc_stderr}");
    // The flight computer refused the played-back and the forged sensor frames ...
    assert!(fc_stderr.contains("(f64, signed)"), "{fc_stderr}");
    assert!(fc_count(fc_stderr, " replayed") > 50, "{fc_stderr}");
    assert!(fc_count(fc_stderr, " unauthenticated") > 50, "{fc_stderr}");
    assert_eq!(fc_count(fc_stderr, " rejected"), 0, "{fc_stderr}");
    assert_eq!(fc_count(fc_stderr, " out of sequence"), 0, "{fc_stderr}");
    // ... and the simulator the played-back and forged answers, as frames not of its flight
    // computer; the forged ones lost were asked for again.
    assert!(link["foreign"].as_u64().unwrap() > 100, "{link}");
    // (No CRC is broken on this path; stale answers, late answers to a retried request, can
    // happen on a loaded machine as on any link.)
    assert_eq!(link["corrupted"], 0, "{link}");
    let reasons: Vec<String> = mcap::MessageStream::new(&run.log)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/dfmav/link")
        .map(|m| String::from_utf8_lossy(&m.data).into_owned())
        .collect();
    let all = reasons.join("\n");
    assert!(all.contains("replayed frame"), "{all}");
    assert!(all.contains("signature does not match"), "{all}");
}

#[test]
fn a_link_key_on_one_side_only_or_another_key_is_a_clear_refusal() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = repo(PAPER);
    let key = key_file(dir.path(), "a.key", "00112233445566778899aabbccddeeff");
    let other = key_file(dir.path(), "b.key", "ffeeddccbbaa99887766554433221100");
    // Half a second of the paper scenario over `link` (`--hil ADDRESS` or `--hil-spawn=...`).
    let over = |link: &[&str], extra: &[&str]| {
        let base = [
            "run",
            &scenario,
            "--set",
            "run.duration=0.5",
            "--no-log",
            "-q",
        ];
        let out = dfmav(&[&base[..], link, extra].concat(), dir.path());
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let run = |address: &str, extra: &[&str]| over(&["--hil", address], extra);
    // The flight computer signs, the simulator does not: refused, exit 2, and the flight
    // computer serves the next simulator (a stranger's Hello cannot stop it).
    let fc = Fc::start(&["--key-file", &key]);
    let (code, stderr) = run(&fc.address, &[]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("it requires a link key"), "{stderr}");
    let (code, stderr) = run(&fc.address, &["--hil-key-file", &key]);
    assert_eq!(code, Some(3), "{stderr}");
    let (code, fc_stderr) = fc.wait();
    assert_eq!(code, Some(0), "{fc_stderr}");
    // The simulator signs, the flight computer does not.
    let fc = Fc::start(&[]);
    let (code, stderr) = run(&fc.address, &["--hil-key-file", &key]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("it has no link key and this run has one"),
        "{stderr}"
    );
    drop(fc);
    // Another key: the flight computer answers nothing at all.
    let fc = Fc::start(&["--key-file", &other]);
    let start = Instant::now();
    let (code, stderr) = run(&fc.address, &["--hil-key-file", &key]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("with this run's link key?"), "{stderr}");
    assert!(start.elapsed() < Duration::from_secs(30));
    drop(fc);
    // Key files a user got wrong: exit 2, before anything is spawned or sent.
    let open = dir.path().join("open.key");
    std::fs::write(&open, "00112233445566778899aabbccddeeff").unwrap();
    for (file, why) in [
        (open.display().to_string(), "readable by others"),
        (
            dir.path().join("none.key").display().to_string(),
            "cannot open it",
        ),
        (dir.path().display().to_string(), "not a regular file"),
    ] {
        let (code, stderr) = run("udp://127.0.0.1:9", &["--hil-key-file", &file]);
        assert_eq!(code, Some(2), "{stderr}");
        assert!(stderr.contains(why), "{why}: {stderr}");
        let fc = dfmav(
            &[
                "fc",
                &scenario,
                "--link",
                "udp://127.0.0.1:0",
                "--key-file",
                &file,
            ],
            dir.path(),
        );
        assert_eq!(fc.status.code(), Some(2), "{fc:?}");
        assert!(String::from_utf8_lossy(&fc.stderr).contains(why));
    }
    // --hil-key-file without a link.
    let out = dfmav(
        &["run", &scenario, "--no-log", "--hil-key-file", &key],
        dir.path(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("need a link"));
    // A spawned flight computer gets the key.
    let (code, stderr) = over(&["--hil-spawn=udp"], &["--hil-key-file", &key]);
    assert_eq!(code, Some(3), "{stderr}");
    assert!(stderr.contains("signed"), "{stderr}");
}
