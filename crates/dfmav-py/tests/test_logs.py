"""The logs as other tools read them: the official `mcap` reader with `mcap-protobuf-support`
decodes every message of a log, of a recovered log, and a WebSocket client receives the live
view. The CLI is the one `cargo test` built (the test command runs it first)."""

import asyncio
import json
import os
import pathlib
import re
import signal
import struct
import subprocess
import time

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import dfmav

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))


def cli():
    for profile in ("debug", "release"):
        path = TARGET / profile / "dfmav"
        if path.exists():
            return str(path)
    raise AssertionError(f"build the CLI first (cargo build): nothing at {TARGET}/{{debug,release}}/dfmav")


def decoded(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return list(reader.iter_decoded_messages())


def test_every_message_of_a_log_decodes_with_the_official_reader(tmp_path):
    log = tmp_path / "paper.mcap"
    summary = dfmav.run(dfmav.Scenario.load(SCENARIOS / "paper_dock_undock.toml"), log=log).summary
    assert summary["termination"] == "mission_complete"
    messages = decoded(log)
    counts = {}
    for _schema, channel, _message, _proto in messages:
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts["/dfmav/state"] == 45_001
    assert counts["/scene/wall"] == 1
    assert set(counts) == {"/dfmav/state", "/dfmav/supervisor", "/dfmav/events", "/tf", "/scene/vehicle", "/scene/wall"}

    states = [p for _s, c, _m, p in messages if c.topic == "/dfmav/state"]
    first, last = states[0], states[-1]
    assert first.t == 0.0 and abs(last.t - 45.0) < 1e-9
    assert abs(first.x - 0.1) < 1e-6 and abs(first.z - 2.8) < 1e-6
    assert first.x_ref == 0.0 and abs(first.z_ref - 3.0) < 1e-6
    assert all(1.0 <= s.thrust <= 29.43 and abs(s.flap) <= 0.5 for s in states)
    # The final state in the log is the summary's, to the log's single precision.
    assert abs(last.x - summary["final_state"]["x"]) < 1e-5 * max(1.0, abs(last.x))
    in_contact = [s for s in states if s.HasField("normal_force")]
    assert 8000 < len(in_contact) < 8300, "about 8.2 s on the wall"

    events = [p for _s, c, _m, p in messages if c.topic == "/dfmav/events"]
    impacts = [e for e in events if e.name in ("elastic", "inelastic")]
    assert [e.name for e in impacts] == ["elastic", "inelastic"]
    assert abs(impacts[0].t - summary["impacts"][0]["t"]) < 1e-12
    assert events[-1].name == "mission_complete"
    tf = [p for _s, c, _m, p in messages if c.topic == "/tf"]
    assert tf[0].parent_frame_id == "world" and tf[0].child_frame_id == "body"
    wall = [p for _s, c, _m, p in messages if c.topic == "/scene/wall"][0]
    assert wall.entities[0].cubes[0].pose.position.x == pytest.approx(5.05)


def test_metadata_names_the_run(tmp_path):
    log = tmp_path / "hover.mcap"
    dfmav.run(dfmav.Scenario.load(SCENARIOS / "hover.toml"), log=log)
    with open(log, "rb") as f:
        reader = make_reader(f)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    meta = metadata["dfmav"]
    assert meta["program"] == "dfmav" and meta["version"] == dfmav.version()
    assert re.fullmatch(r"[0-9a-f]{16}", meta["hash"])
    assert meta["fidelity"] == "paper" and meta["rebound"] == "translational"
    assert meta["scenario"] == (SCENARIOS / "hover.toml").read_text()
    assert meta["overrides"] == ""


def wait_for_partial(directory, size=1 << 20, timeout=60):
    start = time.time()
    while time.time() - start < timeout:
        for entry in directory.iterdir():
            if ".partial" in entry.name and entry.stat().st_size > size:
                return entry
        time.sleep(0.02)
    raise AssertionError("the log did not grow")


def test_a_killed_runs_log_recovers_into_a_file_the_official_reader_reads(tmp_path):
    run = subprocess.Popen(
        [cli(), "run", str(SCENARIOS / "hover.toml"), "-o", "killed.mcap", "--set", "run.duration=20000", "--set", "run.log_every=10", "-q"],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        partial = wait_for_partial(tmp_path)
    finally:
        run.send_signal(signal.SIGKILL)
        run.wait()
    # As left behind, the official reader cannot read it.
    with pytest.raises(Exception):
        decoded(partial)
    out = subprocess.run([cli(), "log", "recover", partial.name, "-o", "recovered.mcap"], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    messages = decoded(tmp_path / "recovered.mcap")
    assert len(messages) > 1000
    kept = re.search(r"(\d+) messages", out.stdout)
    assert kept and int(kept.group(1)) == len(messages), out.stdout
    times = [p.t for _s, c, _m, p in messages if c.topic == "/dfmav/state"]
    assert times == sorted(times) and times[0] == 0.0


def test_the_live_view_serves_state_messages_over_the_foxglove_websocket_protocol(tmp_path):
    import websockets

    run = subprocess.Popen(
        [cli(), "run", str(SCENARIOS / "hover.toml"), "--no-log", "--live", "127.0.0.1:0", "--speed", "2", "--set", "run.duration=6"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        line = run.stderr.readline()
        match = re.search(r"ws://[^:]+:(\d+)", line)
        assert match, line
        port = int(match.group(1))

        async def receive():
            async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:
                channels = {}
                while "/dfmav/state" not in channels:
                    message = json.loads(await asyncio.wait_for(ws.recv(), 10))
                    if message.get("op") == "advertise":
                        channels.update({c["topic"]: c for c in message["channels"]})
                state = channels["/dfmav/state"]
                assert state["encoding"] == "protobuf" and state["schemaName"] == "state.State"
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": state["id"]}]}))
                times = []
                while len(times) < 50:
                    data = await asyncio.wait_for(ws.recv(), 10)
                    if isinstance(data, bytes) and data[0] == 1:
                        subscription, log_time = struct.unpack_from("<IQ", data, 1)
                        assert subscription == 7
                        times.append(log_time)
                return times

        times = asyncio.run(receive())
        assert times == sorted(times) and len(set(times)) == len(times)
    finally:
        run.send_signal(signal.SIGINT)
        run.wait(timeout=30)
