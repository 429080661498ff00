//! Determinism (byte-identical logs and summaries) and the MCAP read back with the `mcap` crate.

mod common;

use std::collections::BTreeMap;

use common::{field, protobuf_fields, scenario};
use dfmav_log::Channel;

fn run_to(dir: &std::path::Path, name: &str, file: &str) -> (Vec<u8>, String) {
    let path = dir.join(file);
    let report = dfmav_scenario::run(&scenario(name), Some(&path)).unwrap();
    assert_eq!(report.log.as_deref(), Some(path.as_path()));
    let summary = serde_json::to_string(&report.summary).unwrap();
    (std::fs::read(&path).unwrap(), summary)
}

#[test]
fn two_runs_give_byte_identical_logs_and_summaries() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["paper_dock_undock.toml", "gusty_dock.toml"] {
        let (log_a, summary_a) = run_to(dir.path(), name, &format!("{name}.a.mcap"));
        let (log_b, summary_b) = run_to(dir.path(), name, &format!("{name}.b.mcap"));
        assert!(log_a == log_b, "{name}: the MCAP files differ");
        assert_eq!(summary_a, summary_b, "{name}");
    }
    // Compressed logs are deterministic too, and hold the same messages.
    let plain = run_to(dir.path(), "paper_dock_undock.toml", "plain.mcap").0;
    let count = |bytes: &[u8]| mcap::MessageStream::new(bytes).unwrap().count();
    for compression in ["lz4", "zstd"] {
        let setting = format!("run.log_compression={compression}");
        let overrides = [dfmav_scenario::Override::parse(&setting).unwrap()];
        let s = scenario("paper_dock_undock.toml")
            .with_overrides(&overrides)
            .unwrap();
        let read = |file: &str| {
            let path = dir.path().join(file);
            dfmav_scenario::run(&s, Some(&path)).unwrap();
            std::fs::read(path).unwrap()
        };
        let a = read(&format!("{compression}.a.mcap"));
        let b = read(&format!("{compression}.b.mcap"));
        assert!(a == b, "{compression}: the MCAP files differ");
        let summary = mcap::Summary::read(&a).unwrap().unwrap();
        assert!(
            summary
                .chunk_indexes
                .iter()
                .all(|c| c.compression == compression)
        );
        assert!(
            a.len() < plain.len() * 3 / 4,
            "{compression}: {} vs {} bytes",
            a.len(),
            plain.len()
        );
        assert_eq!(count(&a), count(&plain));
    }
    // A different seed changes a noisy run.
    let mut noisy = scenario("gusty_dock.toml");
    noisy.config.seed += 1;
    let other = dfmav_scenario::run(&noisy, None).unwrap();
    let base = dfmav_scenario::run(&scenario("gusty_dock.toml"), None).unwrap();
    assert_ne!(
        serde_json::to_string(&other.summary).unwrap(),
        serde_json::to_string(&base.summary).unwrap()
    );
}

#[test]
fn the_log_reads_back_with_channels_schemas_counts_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, _) = run_to(dir.path(), "paper_dock_undock.toml", "paper.mcap");
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let stats = summary.stats.as_ref().expect("statistics");
    assert!(!summary.chunk_indexes.is_empty(), "chunked");
    // Uncompressed by default (`run.log_compression`).
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression.is_empty())
    );
    let topics: BTreeMap<&str, (&str, &str, &str)> = summary
        .channels
        .values()
        .map(|c| {
            let schema = c.schema.as_ref().expect("every channel has a schema");
            (
                c.topic.as_str(),
                (
                    c.message_encoding.as_str(),
                    schema.name.as_str(),
                    schema.encoding.as_str(),
                ),
            )
        })
        .collect();
    assert_eq!(topics.len(), Channel::ALL.len());
    for channel in Channel::ALL {
        let topic = channel.topic();
        let (encoding, _, schema_encoding) = topics
            .get(topic)
            .unwrap_or_else(|| panic!("{topic} missing"));
        assert_eq!(*encoding, "protobuf");
        assert_eq!(*schema_encoding, "protobuf");
    }
    assert_eq!(topics["/tf"].1, "foxglove.FrameTransform");
    assert_eq!(topics["/scene/vehicle"].1, "foxglove.SceneUpdate");
    assert_eq!(topics["/scene/wall"].1, "foxglove.SceneUpdate");

    // Message counts: every one of the 45 001 ticks (0 to 45 s); /tf and the supervisor status
    // every 20th tick; the supervisor also at the eight phase changes; the vehicle scene every
    // 1000th tick and at the two mode switches; one wall; and the events.
    let count = |topic: &str| {
        let id = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap()
            .id;
        stats.channel_message_counts.get(&id).copied().unwrap_or(0)
    };
    assert_eq!(count("/dfmav/state"), 45_001);
    assert_eq!(count("/tf"), 2251);
    // One of the phase changes (10 s) falls on the status grid.
    assert_eq!(count("/dfmav/supervisor"), 2251 + 8 - 1);
    assert_eq!(count("/scene/vehicle"), 46 + 2);
    assert_eq!(count("/scene/wall"), 1);
    // Two impacts, one release, two mode switches, eight phase changes, the goal and the
    // termination.
    assert_eq!(count("/dfmav/events"), 2 + 1 + 2 + 8 + 1 + 1);
    assert_eq!(stats.message_start_time, 0);
    // The termination event is stamped at the end of the run.
    assert_eq!(stats.message_end_time, 45_000_000_000);

    // Every message decodes; the state carries the time and the last event is the termination.
    let mut last_event = None;
    let mut messages = 0;
    let mut previous_t = -1e-3;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let fields = protobuf_fields(&message.data);
        match message.channel.topic.as_str() {
            "/dfmav/events" => last_event = Some(fields),
            "/dfmav/state" => {
                let t = field(&fields, 1).unwrap().f64();
                assert!(
                    (t - previous_t - 1e-3).abs() < 1e-9,
                    "every tick: {previous_t} -> {t}"
                );
                assert_eq!((t * 1e9).round() as u64, message.log_time);
                previous_t = t;
            }
            _ => {}
        }
        messages += 1;
    }
    assert_eq!(messages, stats.message_count);
    let last = last_event.unwrap();
    // Event: t = 1, kind = 2 (Termination = 7), name = 3.
    assert_eq!(field(&last, 2), Some(&common::Field::Varint(7)));
    assert_eq!(field(&last, 3).unwrap().text(), "mission_complete");

    // The scenario and the version are in the metadata.
    let index = summary.metadata_indexes.first().expect("metadata index");
    let metadata = mcap::read::metadata(&bytes, index).unwrap();
    assert_eq!(metadata.name, "dfmav");
    assert!(metadata.metadata["scenario"].contains("paper_dock_undock"));
    assert_eq!(metadata.metadata["version"], env!("CARGO_PKG_VERSION"));
}

#[test]
fn a_failed_run_keeps_a_finished_log_and_never_overwrites() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("run.mcap");
    std::fs::write(&output, b"previous result").unwrap();
    std::fs::write(dir.path().join("run.failed.mcap"), b"an older failure").unwrap();
    // A plan that tolerates no rebound: a controller fault at the first impact. (`[plan]` is
    // the paper file's last table.)
    let text = common::paper_with_run("duration = 16.0") + "max_rebounds = 1\n";
    let scenario = common::parse(&text).unwrap();
    // An existing output is refused before anything runs.
    let refused = dfmav_scenario::run(&scenario, Some(&output)).unwrap_err();
    assert!(
        matches!(&refused, dfmav_scenario::RunError::Output(_)),
        "{refused}"
    );
    std::fs::remove_file(&output).unwrap();
    let report = dfmav_scenario::run(&scenario, Some(&output)).unwrap();
    assert!(!report.summary.succeeded());
    let failed = report.log.unwrap();
    assert_eq!(failed, dir.path().join("run.failed.1.mcap"));
    assert!(!output.exists());
    assert_eq!(
        std::fs::read(dir.path().join("run.failed.mcap")).unwrap(),
        b"an older failure"
    );
    let bytes = std::fs::read(&failed).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("the failed log is finished");
    assert!(summary.stats.unwrap().message_count > 0);
    // Event: kind = 2 (Fault = 5, Termination = 7), name = 3.
    let events: Vec<(Option<common::Field>, String)> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/dfmav/events")
        .map(|m| {
            let fields = protobuf_fields(&m.data);
            (
                field(&fields, 2).cloned(),
                field(&fields, 3).unwrap().text(),
            )
        })
        .collect();
    assert!(
        events
            .iter()
            .any(|(kind, _)| *kind == Some(common::Field::Varint(5))),
        "{events:?}"
    );
    // The run flew on in the safe phase and ended in the fault it raised.
    assert_eq!(events.last().unwrap().1, "repeated_rebounds");
    // No temporary file is left behind.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
