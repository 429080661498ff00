"""The Python bindings: run scenarios, read summaries, get errors that name the problem."""

import pathlib

import pytest

import dfmav

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"


def test_version_matches_the_crates():
    assert dfmav.version() == "0.1.0"


def test_paper_scenario_summary():
    summary = dfmav.run_scenario(SCENARIOS / "paper_dock_undock.toml")
    assert summary["termination"] == "completed"
    assert summary["input_box_ok"] and summary["finite"]
    kinds = [impact["kind"] for impact in summary["impacts"]]
    assert kinds == ["elastic", "inelastic"]
    assert abs(summary["impacts"][0]["t"] - 14.9) < 0.3
    assert len(summary["releases"]) == 1
    assert -15.0 < summary["releases"][0]["theta"] * 180 / 3.141592653589793 < -7.0
    assert [(m["from"], m["to"]) for m in summary["mode_switches"]] == [("FF", "VI"), ("VI", "FF")]
    assert set(summary["final_state"]) == {"x", "xdot", "z", "zdot", "theta", "thetadot"}


def test_runs_are_deterministic_and_logs_are_written(tmp_path):
    log = tmp_path / "hover.mcap"
    first = dfmav.run_scenario(SCENARIOS / "hover.toml", log=log)
    second = dfmav.run_scenario(SCENARIOS / "hover.toml")
    assert first.pop("log") == str(log)
    assert first == second
    assert log.read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_scenarios_from_text_and_a_parameter_study():
    base = (SCENARIOS / "dock_slide_undock.toml").read_text()
    speeds = []
    for push in (0.1, 0.2, 0.3):
        text = base.replace('law = { kind = "accelerate", accel = 0.2 }', f'law = {{ kind = "accelerate", accel = {push} }}')
        summary = dfmav.run_scenario(text=text)
        speeds.append(summary["impacts"][0]["contact_speed"])
    assert speeds == sorted(speeds), "a harder push docks faster"


def test_invalid_scenarios_raise_value_error_naming_key_and_line():
    with pytest.raises(ValueError, match=r"<text>:3:1: `vehicle.masss`: unknown field"):
        dfmav.check_scenario(text="[vehicle]\nmass = 1.5\nmasss = 1.5\n")
    with pytest.raises(ValueError, match=r"`run.tick`"):
        dfmav.run_scenario(text="[run]\nstep = 0.001\ntick = 0.0015\n")
    with pytest.raises(ValueError, match="cannot read the file"):
        dfmav.run_scenario(SCENARIOS / "missing.toml")
    with pytest.raises(ValueError, match="exactly one"):
        dfmav.run_scenario()


def test_check_lists_the_phases():
    names = dfmav.check_scenario(SCENARIOS / "paper_dock_undock.toml")
    assert names[:3] == ["hover", "dock", "recovery"]
