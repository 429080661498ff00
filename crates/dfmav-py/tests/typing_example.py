"""A usage example that mypy checks against the stubs (tests/test_typing.py); also run."""

import pathlib

import numpy as np
import pandas as pd

import dfmav

SCENARIOS = pathlib.Path(__file__).resolve().parents[3] / "scenarios"


def session() -> float:
    sc = dfmav.Scenario.load(SCENARIOS / "hover.toml")
    moved: dfmav.Scenario = sc.with_overrides({"run.duration": 2.0, "vehicle.wall_position": 5.1})
    mass: float = moved.get("vehicle.mass")
    run: dfmav.Run = dfmav.run(moved)
    x_error: float = float(np.max(np.abs(run.state[:, 0] - run.reference[:, 0])))
    assert run.summary is not None and run.summary["termination"] == "mission_complete"
    names: list[str] = run.phase_names
    computer = dfmav.FlightComputer(moved)
    u_m, u_f = computer.tick(0, run.measured[0], False, 0)
    sim = dfmav.Simulator(moved, controller="external")
    while not sim.done:
        frame = sim.sensors()
        assert frame is not None
        sim.step(mass * 9.81, 0.0 * frame["state"][4])
    ticks: int = len(sim.result())
    rows = dfmav.sweep(
        moved,
        {"vehicle.wall_position": {"uniform": (4.9, 5.1)}, "run.fidelity": {"grid": ["paper", "rigid"]}},
        n=2,
        seed=1,
        jobs=1,
    )
    assert isinstance(rows, pd.DataFrame)
    completed: int = int((rows["termination"] == "mission_complete").sum())
    assert completed == len(rows) == 4
    part = dfmav.sweep(moved, {}, n=4, shard=(1, 2))
    runs: list[int] = list(part["run"]) if isinstance(part, pd.DataFrame) else part["run"].tolist()
    assert runs == [1, 3]
    try:
        dfmav.Scenario.from_toml("[vehicle]\nmasss = 1")
    except dfmav.ScenarioError as e:
        line: int | None = e.line
        assert line == 2
    return x_error + u_m + u_f + ticks + len(names) + completed


if __name__ == "__main__":
    print(session())
