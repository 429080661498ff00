"""Scenarios and whole runs from Python: loading, overrides, lookups, pickling, errors that say
where the problem is, and runs that agree with the CLI to the bit."""

import json
import pickle
import subprocess

import numpy as np
import pytest
from conftest import SCENARIOS, cli
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import dfmav

PAPER = SCENARIOS / "paper_dock_undock.toml"


def test_version_matches_the_crates():
    assert dfmav.version() == "0.1.0"


def test_the_paper_scenario_gives_the_clis_summary_events_and_final_state(tmp_path):
    out = subprocess.run(
        [cli(), "run", str(PAPER), "-o", "cli.mcap", "--summary-json", "cli.json", "-q"],
        cwd=tmp_path, capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    cli_summary = json.loads((tmp_path / "cli.json").read_text())
    run = dfmav.run(dfmav.Scenario.load(PAPER))
    assert run.summary == cli_summary
    final = cli_summary["final_state"]
    # Bit-identical: JSON floats round-trip exactly.
    assert list(run.state[-1]) == [final[k] for k in ("x", "xdot", "z", "zdot", "theta", "thetadot")]
    with open(tmp_path / "cli.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        cli_events = [(p.t, p.name, p.description) for _s, c, _m, p in reader.iter_decoded_messages(topics=["/dfmav/events"])]
    assert [(e["t"], e["name"], e["description"]) for e in run.events] == cli_events
    kinds = [e["name"] for e in run.events if e["kind"] == "impact"]
    assert kinds == ["elastic", "inelastic"]


def test_the_trajectory_arrays(tmp_path):
    sc = dfmav.Scenario.load(PAPER)
    run = dfmav.run(sc)
    n = 45_001
    assert len(run) == n
    assert run.t.shape == (n,) and run.t[0] == 0.0 and run.t[-1] == pytest.approx(45.0)
    for name, shape in [("state", (n, 6)), ("measured", (n, 6)), ("reference", (n, 6)), ("command", (n, 2)), ("applied", (n, 2)), ("contact", (n, 3))]:
        assert getattr(run, name).shape == shape, name
        assert getattr(run, name).dtype == np.float64
    assert run.mode.shape == (n,) and set(np.unique(run.mode)) == {0, 1}
    assert run.phase_names == sc.phase_names
    assert run.phase_names[run.phase[0]] == "hover" and run.phase_names[run.phase[-1]] != "hover"
    # The paper's initial state and the first reference.
    assert run.state[0, 0] == pytest.approx(0.1) and run.state[0, 2] == pytest.approx(2.8)
    assert run.reference[0, 2] == pytest.approx(3.0)
    # The normal force exists exactly in contact; alpha_V is the wall's position there.
    in_contact = run.mode == 1
    assert np.all(np.isfinite(run.contact[in_contact, 1])) and np.all(np.isnan(run.contact[~in_contact, 1]))
    assert 8000 < in_contact.sum() < 8300
    assert np.allclose(run.contact[in_contact, 2], 5.0, atol=1e-6)
    assert np.all((run.applied[:, 0] >= 1.0) & (run.applied[:, 0] <= 29.43) & (np.abs(run.applied[:, 1]) <= 0.5))
    assert run.impact_count[-1] == 2
    assert run.log is None


def test_overrides_use_the_clis_paths_and_give_new_validated_scenarios():
    sc = dfmav.Scenario.load(PAPER)
    moved = sc.with_overrides({"vehicle.wall_position": 5.1, "run.fidelity": "rigid", "run.seed": 3, "sensors.noise": {"x": 0.001}})
    assert sc.get("vehicle.wall_position") == 5.0, "the original is unchanged"
    assert moved.get("vehicle.wall_position") == 5.1 and moved.get("run.fidelity") == "rigid"
    assert moved.get("sensors.noise")["x"] == 0.001 and moved.get("run.seed") == 3
    assert moved.overrides == ["vehicle.wall_position=5.1", 'run.fidelity="rigid"', "run.seed=3", "sensors.noise={ x = 0.001 }"]
    # Derived keys give the value the run uses.
    heavy = sc.with_overrides({"vehicle.mass": 2.0})
    assert heavy.get("vehicle.thrust_max") == pytest.approx(2 * 2.0 * 9.81)
    assert moved.get("vehicle.flap_torque_gain") == pytest.approx(0.7071067811865476)
    # Overrides stack, a later one wins, and NumPy scalars are numbers.
    again = moved.with_overrides({"vehicle.wall_position": np.float64(5.2), "run.seed": np.int64(4)})
    assert again.get("vehicle.wall_position") == 5.2 and again.get("run.seed") == 4
    assert isinstance(again.get("run.seed"), int)
    with pytest.raises(dfmav.ScenarioError, match="run.seed"):
        sc.with_overrides({"run.seed": np.True_})
    # The moved wall changes the run; the same override gives the same run.
    a, b = dfmav.run(moved), dfmav.run(sc.with_overrides({"vehicle.wall_position": 5.1, "run.fidelity": "rigid", "run.seed": 3, "sensors.noise": {"x": 0.001}}))
    assert np.array_equal(a.state, b.state)
    assert a.summary["impacts"][0]["t"] != dfmav.run(sc).summary["impacts"][0]["t"]
    with pytest.raises(KeyError, match="vehicle.masss"):
        sc.get("vehicle.masss")
    assert sc.get("plan.builtin") == "paper"


def test_to_toml_is_the_effective_document_and_pickling_keeps_the_scenario():
    sc = dfmav.Scenario.load(SCENARIOS / "dock_slide_undock.toml")
    assert sc.to_toml() == (SCENARIOS / "dock_slide_undock.toml").read_text()
    varied = sc.with_overrides({"plan.phase[2].law.accel": 0.3, "vehicle.wall_position": 5.02})
    text = varied.to_toml()
    reread = dfmav.Scenario.from_toml(text)
    assert reread.get("plan.phase[2].law.accel") == 0.3 and reread.get("vehicle.wall_position") == 5.02
    assert np.array_equal(dfmav.run(reread).state, dfmav.run(varied).state)
    restored = pickle.loads(pickle.dumps(varied))
    assert restored.hash == varied.hash and restored.overrides == varied.overrides and restored.path == varied.path
    assert np.array_equal(dfmav.run(restored).state, dfmav.run(varied).state)


def test_a_parameter_study_from_overrides():
    sc = dfmav.Scenario.load(SCENARIOS / "dock_slide_undock.toml")
    speeds = [dfmav.run(sc.with_overrides({"plan.phase[2].law.accel": push})).summary["impacts"][0]["contact_speed"] for push in (0.1, 0.2, 0.3)]
    assert speeds == sorted(speeds), "a harder push docks faster"


def test_bad_scenario_text_raises_scenario_error_with_line_and_key():
    with pytest.raises(dfmav.ScenarioError) as caught:
        dfmav.Scenario.from_toml("[vehicle]\nmass = 1.5\nmasss = 1.5\n")
    e = caught.value
    assert isinstance(e, ValueError)
    assert (e.path, e.line, e.column, e.key, e.argument) == ("<text>", 3, 1, "vehicle.masss", None)
    assert str(e).startswith("<text>:3:1: `vehicle.masss`: unknown field")
    assert e.message.startswith("unknown field")
    with pytest.raises(dfmav.ScenarioError, match=r"`run.tick`") as caught:
        dfmav.Scenario.from_toml("[run]\nstep = 0.001\ntick = 0.0015\n", name="bad.toml")
    assert caught.value.path == "bad.toml" and caught.value.key == "run.tick" and caught.value.line == 3
    with pytest.raises(dfmav.ScenarioError) as caught:
        dfmav.Scenario.from_toml("[run\n")
    assert caught.value.line == 1 and caught.value.key is None
    with pytest.raises(dfmav.ScenarioError, match="cannot read the file"):
        dfmav.Scenario.load(SCENARIOS / "missing.toml")


def test_bad_overrides_raise_clear_exceptions():
    sc = dfmav.Scenario.load(PAPER)
    with pytest.raises(dfmav.ScenarioError) as caught:
        sc.with_overrides({"vehicle.mass": -1.0})
    e = caught.value
    assert e.key == "vehicle.mass" and e.argument == "vehicle.mass=-1" and e.line is None
    assert str(e) == f"{PAPER}: --set vehicle.mass=-1: `vehicle.mass`: expected a value in [0.001, 1000] kg, found -1"
    with pytest.raises(dfmav.ScenarioError, match="unknown field"):
        sc.with_overrides({"vehicle.masss": 1.0})
    with pytest.raises(dfmav.ScenarioError, match="run.fidelity"):
        sc.with_overrides({"run.fidelity": "stiff"})
    with pytest.raises(ValueError, match="not a key"):
        sc.with_overrides({"vehicle..mass": 1.0})
    with pytest.raises(TypeError, match="vehicle.mass"):
        sc.with_overrides({"vehicle.mass": object()})
    with pytest.raises(TypeError, match="keys must be str"):
        sc.with_overrides({1: 2.0})
    with pytest.raises(TypeError):
        sc.with_overrides([("vehicle.mass", 2.0)])
    with pytest.raises(ValueError, match="64-bit"):
        sc.with_overrides({"run.seed": 2**70})
    with pytest.raises(ValueError, match="nested"):
        deep = 1.0
        for _ in range(40):
            deep = [deep]
        sc.with_overrides({"wind.x": deep})
    with pytest.raises(TypeError):
        dfmav.run("scenarios/hover.toml")


def test_a_log_never_lands_on_its_scenario_file_even_with_force(tmp_path):
    # Issue 18, item 19: the CLI refuses this; the library refuses it for Python too.
    scenario = tmp_path / "short.toml"
    text = '[run]\nduration = 0.2\n[plan]\nbuiltin = "paper"\n'
    scenario.write_text(text)
    (tmp_path / "d").mkdir()
    for log in [scenario, tmp_path / "nodir" / ".." / "short.toml", tmp_path / "d" / ".." / "short.toml"]:
        with pytest.raises(OSError, match="input"):
            dfmav.run(dfmav.Scenario.load(scenario), log=log, force=True)
    assert scenario.read_text() == text
    assert not (tmp_path / "nodir").exists()


def test_a_log_written_from_python_holds_the_runs_state(tmp_path):
    log = tmp_path / "paper.mcap"
    run = dfmav.run(dfmav.Scenario.load(PAPER), log=log)
    assert run.log == str(log)
    with pytest.raises(OSError, match="exists"):
        dfmav.run(dfmav.Scenario.load(PAPER), log=log)
    with open(log, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        states = [p for _s, c, _m, p in reader.iter_decoded_messages(topics=["/dfmav/state"])]
    assert len(states) == len(run)
    columns = lambda *names: np.array([[getattr(s, n) for n in names] for s in states])
    assert np.array_equal(np.array([s.t for s in states]), run.t)
    # Single precision in the log: the run's values rounded to f32, exactly.
    assert np.array_equal(columns("x", "xdot", "z", "zdot", "theta", "thetadot"), run.state.astype(np.float32))
    assert np.array_equal(columns("x_meas", "xdot_meas", "z_meas", "zdot_meas", "theta_meas", "thetadot_meas"), run.measured.astype(np.float32))
    assert np.array_equal(columns("x_ref", "xdot_ref", "z_ref", "zdot_ref", "theta_ref", "thetadot_ref"), run.reference.astype(np.float32))
    assert np.array_equal(columns("thrust_cmd", "flap_cmd"), run.command.astype(np.float32))
    assert np.array_equal(columns("thrust", "flap"), run.applied.astype(np.float32))
    assert np.array_equal(columns("f_x", "alpha_v"), run.contact[:, [0, 2]].astype(np.float32))
    normal = np.array([s.normal_force if s.HasField("normal_force") else np.nan for s in states])
    assert np.array_equal(normal, run.contact[:, 1].astype(np.float32), equal_nan=True)
    assert np.array_equal(np.array([s.mode for s in states]), run.mode)
    assert np.array_equal(np.array([s.phase for s in states]), run.phase)
    assert np.array_equal(np.array([s.impact_count for s in states]), run.impact_count)


def test_read_log_gives_the_run_to_the_logs_precision(tmp_path):
    log = tmp_path / "gusty.mcap"
    sc = dfmav.Scenario.load(SCENARIOS / "gusty_dock.toml")
    run = dfmav.run(sc, log=log)
    read = dfmav.read_log(log)
    assert read.summary is None and read.log == str(log) and read.phase_names == sc.phase_names
    assert np.array_equal(read.t, run.t)
    for column in ("state", "measured", "reference", "command", "applied"):
        assert np.array_equal(getattr(read, column), getattr(run, column).astype(np.float32)), column
    assert np.array_equal(read.contact, run.contact.astype(np.float32), equal_nan=True)
    for column in ("mode", "phase", "impact_count"):
        assert np.array_equal(getattr(read, column), getattr(run, column)), column
    # Events are logged in double precision: exactly the run's.
    assert read.events == run.events


def test_read_log_reads_a_cli_log_with_decimation(tmp_path):
    out = subprocess.run([cli(), "run", str(SCENARIOS / "hover.toml"), "-o", "hover.mcap", "--set", "run.log_every=10", "-q"], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    read = dfmav.read_log(tmp_path / "hover.mcap")
    run = dfmav.run(dfmav.Scenario.load(SCENARIOS / "hover.toml"))
    assert np.array_equal(read.state, run.state[::10].astype(np.float32))
    assert [e["name"] for e in read.events] == [e["name"] for e in run.events]
    with pytest.raises(OSError):
        dfmav.read_log(tmp_path / "missing.mcap")
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file")
    with pytest.raises(ValueError, match="not a readable MCAP"):
        dfmav.read_log(tmp_path / "junk.mcap")


def test_read_log_reads_a_cut_log_up_to_the_cut_and_its_recovered_rewrite(tmp_path):
    # The one reader of logs (`dfmav info`'s): a killed run's log is read up to the damage.
    log = tmp_path / "hover.mcap"
    whole = dfmav.read_log(dfmav.run(dfmav.Scenario.load(SCENARIOS / "hover.toml"), log=log).log)
    data = log.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    cut = dfmav.read_log(tmp_path / "cut.mcap")
    assert 1000 < len(cut) < len(whole)
    assert np.array_equal(cut.t, whole.t[: len(cut)])
    assert np.array_equal(cut.state, whole.state[: len(cut)])
    out = subprocess.run([cli(), "log", "recover", "cut.mcap", "-o", "recovered.mcap"], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    recovered = dfmav.read_log(tmp_path / "recovered.mcap")
    assert len(recovered) >= len(cut) - 1000
    assert np.array_equal(recovered.state, whole.state[: len(recovered)])


def test_the_log_readers_field_numbers_are_the_schemas(tmp_path):
    """read_log looks field numbers up by name in the log's own schema; the official protobuf
    runtime reads the same numbers from that schema."""
    from google.protobuf import descriptor_pb2

    log = tmp_path / "hover.mcap"
    dfmav.run(dfmav.Scenario.load(SCENARIOS / "hover.toml"), log=log)
    with open(log, "rb") as f:
        reader = make_reader(f)
        schemas = {c.topic: reader.get_summary().schemas[c.schema_id] for c in reader.get_summary().channels.values()}
    for topic, message, expected_fields in [("/dfmav/state", "State", 43), ("/dfmav/events", "Event", 15), ("/dfmav/events", "Six", 6)]:
        data = schemas[topic].data
        descriptors = descriptor_pb2.FileDescriptorSet.FromString(data)
        def walk(types):
            for m in types:
                yield m
                yield from walk(m.nested_type)

        official = {f.name: f.number for file in descriptors.file for m in walk(file.message_type) if m.name == message for f in m.field}
        assert len(official) == expected_fields, (message, official)
        assert dfmav._schema_fields(data, message) == official


def spin_rate(work):
    """How fast this thread runs Python (loop turns per second) while `work` runs in another."""
    import threading
    import time

    worker = threading.Thread(target=work)
    start = time.perf_counter()
    worker.start()
    spins = 0
    while worker.is_alive():
        spins += 1
    return spins / (time.perf_counter() - start)


def test_run_and_read_log_release_the_gil(tmp_path):
    """While a run computes (or a log is decoded) in another thread, this thread keeps running
    Python at a good part of the speed it has while the other thread sleeps (about half on two
    busy cores; a call that held the GIL would leave it under 2 %)."""
    import time

    sc = dfmav.Scenario.load(PAPER).with_overrides({"run.duration": 90.0})
    result = {}
    idle = spin_rate(lambda: time.sleep(0.4))
    busy = spin_rate(lambda: result.setdefault("run", dfmav.run(sc, log=tmp_path / "long.mcap")))
    assert len(result["run"]) == 90_001
    assert busy > 0.1 * idle, (busy, idle)
    reading = spin_rate(lambda: result.setdefault("read", dfmav.read_log(tmp_path / "long.mcap")))
    assert len(result["read"]) == 90_001
    assert reading > 0.1 * idle, (reading, idle)


def test_malformed_protobuf_in_a_log_is_a_value_error():
    # A length-delimited field that claims more bytes than there are, and an overlong varint.
    for data in (b"\x0a\xff\xff\xff\xff\xff\xff\xff\xff\x7f", b"\x08" + b"\xff" * 11, b"\x0f"):
        with pytest.raises(ValueError, match="malformed"):
            dfmav._schema_fields(data, "State")


def test_a_run_pickles_as_plain_data():
    run = dfmav.run(dfmav.Scenario.load(SCENARIOS / "hover.toml"))
    back = pickle.loads(pickle.dumps(run))
    for column in ("t", "state", "measured", "mode", "phase", "command", "applied", "reference", "impact_count"):
        assert np.array_equal(getattr(back, column), getattr(run, column)), column
    assert np.array_equal(back.contact, run.contact, equal_nan=True)
    assert back.events == run.events and back.summary == run.summary and back.phase_names == run.phase_names and back.log is None


def test_an_estimating_run_has_its_estimate_and_sensors_and_its_log_gives_them_back(tmp_path):
    sc = dfmav.Scenario.load(SCENARIOS / "paper_dock_undock.toml").with_overrides(
        {"sensors.kind": "imu"}
    )
    log = tmp_path / "imu.mcap"
    run = dfmav.run(sc, log=log)
    n = len(run)
    assert run.estimate.shape == (n, 6) and run.estimate_var.shape == (n, 9)
    assert run.estimator.shape == (n, 8) and run.sensors.shape == (n, 7)
    status = run.estimator[:, 0]
    # It waits 10 ticks for its first fix (10 ms late), then is valid to the end.
    assert (status[:10] == 0).all() and (status[10:] == 1).all()
    assert np.isnan(run.estimate[:10]).all() and np.isfinite(run.estimate[10:]).all()
    valid = status == 1
    error = run.estimate[valid] - run.state[valid]
    position = np.sqrt(np.mean(error[:, 0] ** 2 + error[:, 2] ** 2))
    assert position < 2e-3, position
    # Most errors within the filter's 3 sigma (x: column 0 of both).
    inside = np.abs(error[:, 0]) <= 3 * np.sqrt(run.estimate_var[valid, 0])
    assert inside.mean() > 0.98
    # The IMU from the second tick on; a fix every 10 ticks, taken 10 ms before it arrives.
    assert np.isnan(run.sensors[0, :3]).all() and np.isfinite(run.sensors[1:, :3]).all()
    arrived = np.isfinite(run.sensors[:, 3])
    assert 1000 < arrived.sum() <= n // 10 + 1
    lag = run.t[arrived] - run.sensors[arrived, 3]
    assert np.allclose(lag, 0.010, atol=1e-9), lag[:5]
    # The hover's gyro reads the pitch rate plus its bias, which the filter learns.
    assert abs(np.nanmedian(run.sensors[:, 0] - run.state[:, 5]) - run.estimator[-1, 2]) < 2e-3
    # The log gives the same columns, to its precision (the times exactly).
    read = dfmav.read_log(log)
    for column in ("estimate", "estimate_var", "estimator", "sensors"):
        assert np.array_equal(getattr(read, column), getattr(run, column), equal_nan=True), column
    # A run without an estimator: NaN, in the run and in its log.
    plain = dfmav.run(dfmav.Scenario.load(SCENARIOS / "paper_dock_undock.toml"))
    assert np.isnan(plain.estimate).all() and np.isnan(plain.sensors).all()
