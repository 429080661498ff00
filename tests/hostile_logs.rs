//! Hostile log files (issue 18): decompression bombs, oversized declarations, flipped bits and
//! files that are not files, read by `dfmav info`, `dfmav plot` and `dfmav log recover` under a
//! 512 MB address-space limit. None may abort, panic or allocate past the limit; each ends with
//! a readable answer (exit 0, damage reported) or a refusal (exit 2).

use std::path::Path;
use std::process::{Command, Output};

/// 512 MB of address space, in KiB for `ulimit -v`.
const LIMIT_KIB: u64 = 512 * 1024;

/// `dfmav ARGS` in `dir` under the memory limit.
fn limited(args: &[&str], dir: &Path) -> Output {
    let mut script = format!("ulimit -v {LIMIT_KIB} && exec \"$0\"");
    for i in 1..=args.len() {
        script.push_str(&format!(" \"${i}\""));
    }
    Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_dfmav"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
    out.push(opcode);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

fn string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// The records inside a chunk: a schema, a channel, and a message whose record claims
/// `message_len` bytes (followed by `payload` zeros).
fn inner_records(message_len: u64, payload: usize) -> Vec<u8> {
    let mut inner = Vec::new();
    let mut schema = Vec::new();
    schema.extend_from_slice(&1u16.to_le_bytes());
    string(&mut schema, "state.State");
    string(&mut schema, "protobuf");
    string(&mut schema, "");
    record(&mut inner, 0x03, &schema);
    let mut channel = Vec::new();
    channel.extend_from_slice(&1u16.to_le_bytes());
    channel.extend_from_slice(&1u16.to_le_bytes());
    string(&mut channel, "/dfmav/state");
    string(&mut channel, "protobuf");
    channel.extend_from_slice(&0u32.to_le_bytes());
    record(&mut inner, 0x04, &channel);
    inner.push(0x05);
    inner.extend_from_slice(&message_len.to_le_bytes());
    inner.extend_from_slice(&1u16.to_le_bytes());
    inner.extend_from_slice(&0u32.to_le_bytes());
    inner.extend_from_slice(&0u64.to_le_bytes());
    inner.extend_from_slice(&0u64.to_le_bytes());
    inner.resize(inner.len() + payload, 0);
    inner
}

/// An MCAP file with one chunk of `compression` holding `data` (already compressed) and
/// declaring `uncompressed` bytes.
fn log_with_chunk(compression: &str, data: &[u8], uncompressed: u64) -> Vec<u8> {
    let mut out = b"\x89MCAP0\r\n".to_vec();
    let mut header = Vec::new();
    string(&mut header, "");
    string(&mut header, "hostile");
    record(&mut out, 0x01, &header);
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&uncompressed.to_le_bytes());
    chunk.extend_from_slice(&0u32.to_le_bytes());
    string(&mut chunk, compression);
    chunk.extend_from_slice(&(data.len() as u64).to_le_bytes());
    chunk.extend_from_slice(data);
    record(&mut out, 0x06, &chunk);
    record(&mut out, 0x0F, &0u32.to_le_bytes());
    let mut footer = Vec::new();
    footer.extend_from_slice(&0u64.to_le_bytes());
    footer.extend_from_slice(&0u64.to_le_bytes());
    footer.extend_from_slice(&0u32.to_le_bytes());
    record(&mut out, 0x02, &footer);
    out.extend_from_slice(b"\x89MCAP0\r\n");
    out
}

/// What every reader must do with a hostile file: not crash, not run out of memory.
fn survives(output: &Output, what: &str) {
    let code = output.status.code();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        matches!(code, Some(0 | 2)),
        "{what}: exit {code:?} (134 abort, 101 panic, None a signal)\nstdout: {}\nstderr: {stderr}",
        String::from_utf8_lossy(&output.stdout)
    );
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    assert!(!stderr.contains("memory allocation"), "{what}: {stderr}");
}

fn every_reader(dir: &Path, file: &str) {
    survives(&limited(&["info", file], dir), &format!("info {file}"));
    survives(
        &limited(&["info", file, "--json"], dir),
        &format!("info --json {file}"),
    );
    survives(
        &limited(&["plot", file, "-o", &format!("{file}.figures")], dir),
        &format!("plot {file}"),
    );
    let recovered = format!("{file}.recovered.mcap");
    let recover = limited(&["log", "recover", file, "-o", &recovered], dir);
    survives(&recover, &format!("recover {file}"));
    if recover.status.success() {
        // recover never writes a file that `info` rejects.
        let info = limited(&["info", &recovered], dir);
        assert!(
            info.status.success(),
            "info on the recovery of {file}: {}",
            String::from_utf8_lossy(&info.stderr)
        );
    }
}

#[test]
fn zstd_and_lz4_bombs_are_refused_within_512_mb() {
    let dir = tempfile::tempdir().unwrap();
    // 4 GB and 16 GB declared by the chunk, the data small (the reproducers of issue 18).
    let inner = inner_records(40, 0);
    let zstd_data = zstd::encode_all(inner.as_slice(), 1).unwrap();
    for (name, claim) in [("zstd4g.mcap", 4_u64 << 30), ("zstd16g.mcap", 16 << 30)] {
        std::fs::write(
            dir.path().join(name),
            log_with_chunk("zstd", &zstd_data, claim),
        )
        .unwrap();
        every_reader(dir.path(), name);
    }
    // A message inside the chunk that claims 4 GB, in a stream that really expands to 600 MB
    // of zeros from a few hundred kilobytes.
    let bomb = inner_records(4 << 30, 600 << 20);
    let zstd_bomb = zstd::encode_all(bomb.as_slice(), 3).unwrap();
    assert!(zstd_bomb.len() < 1 << 20, "{}", zstd_bomb.len());
    std::fs::write(
        dir.path().join("zstdbomb.mcap"),
        log_with_chunk("zstd", &zstd_bomb, bomb.len() as u64),
    )
    .unwrap();
    every_reader(dir.path(), "zstdbomb.mcap");
    let mut lz4_bomb = Vec::new();
    {
        let mut encoder = lz4::EncoderBuilder::new().build(&mut lz4_bomb).unwrap();
        std::io::Write::write_all(&mut encoder, &bomb).unwrap();
        let (_, result) = encoder.finish();
        result.unwrap();
    }
    std::fs::write(
        dir.path().join("lz4bomb.mcap"),
        log_with_chunk("lz4", &lz4_bomb, 4 << 30),
    )
    .unwrap();
    every_reader(dir.path(), "lz4bomb.mcap");
}

#[test]
fn oversized_declarations_and_non_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    // A top-level record declaring 2^63 bytes, and one declaring more than the file holds.
    let mut huge = b"\x89MCAP0\r\n".to_vec();
    huge.push(0x03);
    huge.extend_from_slice(&(1_u64 << 63).to_le_bytes());
    huge.extend_from_slice(&[0; 64]);
    std::fs::write(dir.path().join("huge.mcap"), &huge).unwrap();
    every_reader(dir.path(), "huge.mcap");
    let info = limited(&["info", "/dev/zero"], dir.path());
    survives(&info, "info /dev/zero");
    assert_eq!(info.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&info.stderr).contains("not a regular file"),
        "{}",
        String::from_utf8_lossy(&info.stderr)
    );
}

/// Runs the hover scenario for `duration` s with `compression` into `<compression>.mcap` in
/// `dir`; the log's name.
fn hover_log(dir: &Path, compression: &str, duration: &str) -> String {
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/hover.toml");
    let name = format!("{compression}.mcap");
    let run = Command::new(env!("CARGO_BIN_EXE_dfmav"))
        .args(["run", scenario, "-q", "-o", &name])
        .args(["--set", &format!("run.duration={duration}")])
        .args(["--set", &format!("run.log_compression=\"{compression}\"")])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    name
}

/// A deterministic stream of pseudo-random numbers (SplitMix64).
struct Mix(u64);

impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

#[test]
fn flipped_bits_and_cuts_never_crash_info_or_recover_within_512_mb() {
    let dir = tempfile::tempdir().unwrap();
    let mut logs = Vec::new();
    for compression in ["none", "zstd", "lz4"] {
        let name = hover_log(dir.path(), compression, "0.3");
        logs.push(std::fs::read(dir.path().join(&name)).unwrap());
    }
    // 120 mutants of each: one to four flipped bytes, half of them in the first 4 KiB (the
    // header, schemas and channels), and one in ten also cut.
    let mut mix = Mix(20_261_218);
    let mut names = Vec::new();
    for (index, log) in logs.iter().enumerate() {
        for mutant in 0..120 {
            let mut bytes = log.clone();
            for _ in 0..=mix.below(4) {
                let span = if mix.below(2) == 0 {
                    4096.min(bytes.len())
                } else {
                    bytes.len()
                };
                let at = mix.below(span);
                bytes[at] ^= 1 << mix.below(8);
            }
            if mix.below(10) == 0 {
                bytes.truncate(mix.below(bytes.len()));
            }
            let name = format!("m{index}-{mutant}.mcap");
            std::fs::write(dir.path().join(&name), &bytes).unwrap();
            names.push(name);
        }
    }
    // One shell under the limit runs every reader on every mutant and prints the exit codes.
    let script = format!(
        "ulimit -v {LIMIT_KIB} && for f in m*.mcap; do \
           \"$0\" info \"$f\" > /dev/null 2> \"$f.info.err\"; i=$?; \
           \"$0\" log recover \"$f\" -o \"$f.rec\" > /dev/null 2> \"$f.rec.err\"; r=$?; \
           v=0; if [ $r -eq 0 ]; then \"$0\" info \"$f.rec\" > /dev/null 2> \"$f.recinfo.err\"; v=$?; fi; \
           echo \"$f $i $r $v\"; done"
    );
    let out = Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_dfmav"))
        .current_dir(dir.path())
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&out.stdout);
    assert_eq!(report.lines().count(), names.len(), "{report}");
    let mut failures = Vec::new();
    for line in report.lines() {
        let fields: Vec<&str> = line.split(' ').collect();
        let [file, info, recover, recovered_info] = fields.as_slice() else {
            panic!("{line}");
        };
        let stderr = |suffix: &str| {
            std::fs::read_to_string(dir.path().join(format!("{file}.{suffix}"))).unwrap_or_default()
        };
        if !matches!(*info, "0" | "2") || stderr("info.err").contains("panicked") {
            failures.push(format!("info {file}: exit {info}: {}", stderr("info.err")));
        }
        if !matches!(*recover, "0" | "2") || stderr("rec.err").contains("panicked") {
            failures.push(format!(
                "recover {file}: exit {recover}: {}",
                stderr("rec.err")
            ));
        }
        if *recovered_info != "0" {
            failures.push(format!(
                "info on the recovery of {file}: exit {recovered_info}: {}",
                stderr("recinfo.err")
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// `dfmav info --json` of `file` in `dir`: the state messages it reads, and its damage note.
fn states_read(dir: &Path, file: &str) -> (u64, Option<String>) {
    let out = limited(&["info", file, "--json"], dir);
    assert!(
        out.status.success(),
        "info {file}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let review: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let states = review["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == "/dfmav/state")
        .map_or(0, |c| c["messages"].as_u64().unwrap());
    (states, review["damage"].as_str().map(ToOwned::to_owned))
}

#[test]
fn recover_resynchronises_after_damaged_framing_and_uses_the_summary() {
    // Issue 18, item 5: a flipped bit in the header record's length recovered 0 of 2 208
    // messages; flips in the first zstd chunk lost the channels and every later message.
    let dir = tempfile::tempdir().unwrap();
    for compression in ["none", "zstd"] {
        let name = hover_log(dir.path(), compression, "10.0");
        let bytes = std::fs::read(dir.path().join(&name)).unwrap();
        let (whole, _) = states_read(dir.path(), &name);
        assert_eq!(whole, 10_001);
        // The header record's length (bytes 9-16), one bit of its high byte.
        let mut header = bytes.clone();
        header[15] ^= 0x10;
        let file = format!("{compression}-header.mcap");
        std::fs::write(dir.path().join(&file), &header).unwrap();
        let out = limited(
            &["log", "recover", &file, "-o", &format!("{file}.rec")],
            dir.path(),
        );
        let report = String::from_utf8_lossy(&out.stdout).into_owned()
            + &String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{report}");
        assert!(report.contains("resynchronised"), "{report}");
        assert!(
            !report.contains("ends without a summary or footer"),
            "{report}"
        );
        let (states, damage) = states_read(dir.path(), &format!("{file}.rec"));
        assert_eq!((states, damage), (whole, None), "{report}");
        if compression == "zstd" {
            // A flipped byte inside the first chunk's compressed data: its messages are lost
            // from the damage on, but the channels come from the summary and every later chunk
            // is kept.
            let mut chunk = bytes.clone();
            let at = bytes.windows(4).position(|w| w == b"zstd").unwrap() + 40;
            chunk[at] ^= 0xff;
            let file = "zstd-chunk.mcap";
            std::fs::write(dir.path().join(file), &chunk).unwrap();
            let out = limited(
                &["log", "recover", file, "-o", "zstd-chunk.rec.mcap"],
                dir.path(),
            );
            let report = String::from_utf8_lossy(&out.stdout).into_owned()
                + &String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "{report}");
            let (states, _) = states_read(dir.path(), "zstd-chunk.rec.mcap");
            assert!(states > whole / 2, "{states} of {whole}: {report}");
        }
    }
}
