//! Determinism (byte-identical logs and summaries) and the MCAP read back with the `mcap` crate.

mod common;

use std::collections::BTreeMap;

use common::scenario;
use dfmav_sim::log::TOPICS;

fn run_to(dir: &std::path::Path, name: &str, file: &str) -> (Vec<u8>, String) {
    let path = dir.join(file);
    let report = dfmav_sim::run(&scenario(name), Some(&path)).unwrap();
    assert_eq!(report.log.as_deref(), Some(path.as_path()));
    let summary = serde_json::to_string(&report.summary).unwrap();
    (std::fs::read(&path).unwrap(), summary)
}

#[test]
fn two_runs_give_byte_identical_logs_and_summaries() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["paper_dock_undock.toml", "gusty_dock.toml"] {
        let (log_a, summary_a) = run_to(dir.path(), name, "a.mcap");
        let (log_b, summary_b) = run_to(dir.path(), name, "b.mcap");
        assert!(log_a == log_b, "{name}: the MCAP files differ");
        assert_eq!(summary_a, summary_b, "{name}");
    }
    // A different seed changes a noisy run.
    let mut noisy = scenario("gusty_dock.toml");
    noisy.config.seed += 1;
    let other = dfmav_sim::run(&noisy, None).unwrap();
    let base = dfmav_sim::run(&scenario("gusty_dock.toml"), None).unwrap();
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
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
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
    for topic in TOPICS {
        let (encoding, _, schema_encoding) = topics
            .get(topic)
            .unwrap_or_else(|| panic!("{topic} missing"));
        assert_eq!(*encoding, "json");
        assert_eq!(*schema_encoding, "jsonschema");
    }
    assert_eq!(topics["/tf"].1, "foxglove.FrameTransform");
    assert_eq!(topics["/scene/vehicle"].1, "foxglove.SceneUpdate");
    assert_eq!(topics["/scene/wall"].1, "foxglove.SceneUpdate");

    // Message counts: 45 000 ticks logged every 20th; the vehicle scene every 1000th tick and
    // at the two mode switches; one wall; and the events.
    let count = |topic: &str| {
        let id = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap()
            .id;
        stats.channel_message_counts.get(&id).copied().unwrap_or(0)
    };
    for topic in [
        "/dfmav/state",
        "/dfmav/reference",
        "/dfmav/command",
        "/dfmav/contact",
        "/dfmav/supervisor",
        "/tf",
    ] {
        assert_eq!(count(topic), 2250, "{topic}");
    }
    assert_eq!(count("/scene/vehicle"), 45 + 2);
    assert_eq!(count("/scene/wall"), 1);
    // Two impacts, one release, two mode switches, eight phase changes and the termination.
    assert_eq!(count("/dfmav/events"), 2 + 1 + 2 + 8 + 1);
    assert_eq!(stats.message_start_time, 0);
    // The termination event is stamped at the end of the run.
    assert_eq!(stats.message_end_time, 45_000_000_000);

    // Every message decodes as JSON; the last event is the termination.
    let mut last_event = None;
    let mut messages = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let value: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
        if message.channel.topic == "/dfmav/events" {
            last_event = Some(value);
        }
        messages += 1;
    }
    assert_eq!(messages, stats.message_count);
    let last = last_event.unwrap();
    assert_eq!(last["kind"], "termination");
    assert_eq!(last["detail"]["cause"], "completed");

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
    let report = dfmav_sim::run(&common::parse(&text).unwrap(), Some(&output)).unwrap();
    assert!(!report.summary.succeeded());
    let failed = report.log.unwrap();
    assert_eq!(failed, dir.path().join("run.failed.1.mcap"));
    assert_eq!(std::fs::read(&output).unwrap(), b"previous result");
    assert_eq!(
        std::fs::read(dir.path().join("run.failed.mcap")).unwrap(),
        b"an older failure"
    );
    let bytes = std::fs::read(&failed).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("the failed log is finished");
    assert!(summary.stats.unwrap().message_count > 0);
    let events: Vec<serde_json::Value> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/dfmav/events")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    assert!(events.iter().any(|e| e["kind"] == "fault"));
    assert_eq!(events.last().unwrap()["kind"], "termination");
    // No temporary file is left behind.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
