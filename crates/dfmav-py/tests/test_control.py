"""Controllers and plants in Python: the `Simulator` stepped by the built-in controller or by
a Python controller, and the Rust `FlightComputer` against a Python plant."""

import math
import time

import numpy as np
import pytest
from conftest import SCENARIOS

import dfmav

PAPER = SCENARIOS / "paper_dock_undock.toml"
HOVER = SCENARIOS / "hover.toml"


@pytest.mark.parametrize("name", ["paper_dock_undock.toml", "gusty_dock.toml"])
def test_the_builtin_controller_stepped_from_python_reproduces_run(name):
    sc = dfmav.Scenario.load(SCENARIOS / name)
    sim = dfmav.Simulator(sc, controller="builtin")
    assert sim.t == 0.0 and not sim.done
    ticks = 0
    while not sim.done:
        if ticks % 1000 == 0:
            frame = sim.sensors()  # looking does not change the run
            assert frame["t_ns"] == sim.t_ns and frame["state"].shape == (6,)
        sim.step()
        ticks += 1
    assert sim.sensors() is None and sim.step() is True
    stepped, whole = sim.result(), dfmav.run(sc)
    assert ticks == len(whole)
    for column in ("t", "state", "measured", "mode", "phase", "command", "applied", "reference", "impact_count"):
        assert np.array_equal(getattr(stepped, column), getattr(whole, column)), column
    assert np.array_equal(stepped.contact, whole.contact, equal_nan=True)
    assert stepped.events == whole.events
    assert stepped.summary == whole.summary == sim.summary()


def pd_hover(params, frame, target=(0.0, 3.0)):
    """A PD hover controller: thrust holds the height, the flap tilts the vehicle towards the
    target (the pitch loop inside the position loop)."""
    x, xdot, z, zdot, theta, thetadot = frame["state"]
    mass, g, inertia, k_tau = params
    thrust = mass * (g + 4.0 * (target[1] - z) - 4.0 * zdot) / math.cos(theta)
    theta_ref = max(-0.3, min(0.3, -(1.0 * (x - target[0]) + 2.0 * xdot) / g))
    flap = inertia * (25.0 * (theta - theta_ref) + 10.0 * thetadot) / (k_tau * thrust)
    return thrust, flap


def test_a_python_pd_controller_holds_hover_within_a_centimetre():
    sc = dfmav.Scenario.load(HOVER)
    params = tuple(sc.get(f"vehicle.{k}") for k in ("mass", "gravity", "inertia", "flap_torque_gain"))
    sim = dfmav.Simulator(sc, controller="external")
    start = time.perf_counter()
    while not sim.done:
        sim.step(*pd_hover(params, sim.sensors()))
    elapsed = time.perf_counter() - start
    run = sim.result()
    ticks = len(run)
    print(f"\nSimulator with a Python controller: {ticks} ticks in {elapsed:.3f} s, {ticks / elapsed:.0f} ticks/s")
    settled = run.t >= 15.0
    assert np.max(np.abs(run.state[settled, 0] - 0.0)) < 0.01
    assert np.max(np.abs(run.state[settled, 2] - 3.0)) < 0.01
    # It had something to do: the start is 10 cm and 20 cm away.
    assert abs(run.state[0, 0] - 0.1) < 1e-12 and abs(run.state[0, 2] - 2.8) < 1e-12
    assert run.summary["termination"] == "mission_complete" and run.summary["input_box_ok"]
    # The run records the external commands.
    assert np.array_equal(run.command[0], np.array(pd_hover(params, {"state": run.measured[0]})))


def test_bad_commands_and_controllers_raise_clear_exceptions():
    sc = dfmav.Scenario.load(HOVER)
    with pytest.raises(ValueError, match="builtin"):
        dfmav.Simulator(sc, controller="python")
    sim = dfmav.Simulator(sc, controller="external")
    with pytest.raises(ValueError, match="u_M must be finite"):
        sim.step(math.nan, 0.0)
    with pytest.raises(ValueError, match="u_F must be finite"):
        sim.step(14.7, math.inf)
    with pytest.raises(TypeError, match="both"):
        sim.step(14.7)
    with pytest.raises(TypeError):
        sim.step("14.7", 0.0)
    with pytest.raises(RuntimeError, match="not ended"):
        sim.summary()
    assert sim.t == 0.0, "a refused command does not advance"
    builtin = dfmav.Simulator(sc)
    with pytest.raises(TypeError, match="its own command"):
        builtin.step(14.7, 0.0)


def test_the_flight_computer_replays_the_closed_loop_exactly():
    """Fed the frames the simulator gave it, the flight computer gives the same commands, up to
    the first release (where the simulator also evaluates it off the tick grid)."""
    sc = dfmav.Scenario.load(PAPER)
    run = dfmav.run(sc)
    release = next(e["t"] for e in run.events if e["kind"] == "release")
    computer = dfmav.FlightComputer(sc)
    assert computer.phase == "hover" and computer.tick_ns == 1_000_000
    n = int(np.searchsorted(run.t, release))
    commands = np.array([
        computer.tick(round(t * 1e9), state, bool(mode), int(count))
        for t, state, mode, count in zip(run.t[:n], run.measured[:n], run.mode[:n], run.impact_count[:n])
    ])
    assert n > 25_000
    assert np.array_equal(commands, run.command[:n])
    assert computer.phase == run.phase_names[run.phase[n - 1]]
    telemetry = computer.telemetry()
    assert telemetry["mode"] == "VI" and telemetry["command"] == tuple(run.command[n - 1])


def rk4(derivative, state, u, h):
    k1 = derivative(state, u)
    k2 = derivative(state + h / 2 * k1, u)
    k3 = derivative(state + h / 2 * k2, u)
    k4 = derivative(state + h * k3, u)
    return state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_the_flight_computer_against_a_python_plant_matches_the_rust_closed_loop():
    sc = dfmav.Scenario.load(HOVER).with_overrides({"run.duration": 5.0})
    v = {k: sc.get(f"vehicle.{k}") for k in ("mass", "gravity", "inertia", "flap_lift_gain", "flap_torque_gain", "ram_drag")}
    assert sc.get("run.step") == sc.get("run.tick"), "one RK4 step per tick, as in Rust"

    def free_flight(s, u):
        """The FF plant (1) (SPEC 3), no wind."""
        x, xdot, z, zdot, theta, thetadot = s
        thrust, flap = u
        lift = v["flap_lift_gain"] * thrust * flap
        sin, cos = math.sin(theta), math.cos(theta)
        return np.array([
            xdot,
            (thrust * sin + lift * cos - v["ram_drag"] * xdot) / v["mass"],
            zdot,
            (thrust * cos - lift * sin) / v["mass"] - v["gravity"],
            thetadot,
            -v["flap_torque_gain"] * thrust * flap / v["inertia"],
        ])

    computer = dfmav.FlightComputer(sc)
    h = sc.get("run.tick")
    state = np.array([0.1, 0.0, 2.8, 0.0, 0.0, 0.0])
    states = []
    for k in range(round(5.0 / h) + 1):
        states.append(state)
        u = computer.tick(k * computer.tick_ns, state, False, 0)
        state = rk4(free_flight, state, u, h)
    rust = dfmav.run(sc)
    assert np.max(np.abs(np.array(states) - rust.state)) < 1e-9
    assert abs(rust.state[-1, 2] - rust.state[0, 2]) > 0.1, "the height moved"


def test_the_flight_computer_rejects_bad_arguments_and_flags_nan_measurements():
    computer = dfmav.FlightComputer(dfmav.Scenario.load(HOVER))
    good = [0.1, 0.0, 2.8, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        computer.tick(0, np.zeros((1, 6)), False, 0)
    with pytest.raises(ValueError, match="6 entries"):
        computer.tick(0, [0.0] * 5, False, 0)
    with pytest.raises(TypeError, match="6 numbers"):
        computer.tick(0, "abcdef", False, 0)
    with pytest.raises(TypeError):
        computer.tick(0.5, good, False, 0)
    with pytest.raises(TypeError):
        computer.tick(0, good, "no", 0)
    with pytest.raises(OverflowError):
        computer.tick(0, good, False, -1)
    thrust, flap = computer.tick(0, np.array(good), False, 0)
    assert math.isfinite(thrust) and math.isfinite(flap)
    assert computer.faults == []
    nan = computer.tick(1_000_000, [math.nan] + good[1:], False, 0)
    assert nan == computer.safe_command()
    assert "invalid_measurement" in computer.faults
    assert computer.telemetry()["new_fault"] == "invalid_measurement"
