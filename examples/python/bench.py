"""Python-side timings of the bindings: one paper run, `Simulator` stepped by a Python controller
(ticks per second), and a 1000-run sweep (the robustness study's variations, 500 draws of each
plan). The figures in `docs/python.md` and `BENCHMARKS.md` come from this script:

    .venv/bin/python examples/python/bench.py              # the module setup-python.sh built
    .venv/bin/python examples/python/bench.py --draws 50   # a shorter sweep (100 runs)

It prints the load average first: on a shared machine the figures are lower bounds.
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import statistics
import sys
import time
from typing import Any, Callable

import dfmav

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from dask_sweep import ROBUSTNESS, SEED, robustness_base  # noqa: E402


def pd_hover(params: tuple[float, float, float, float], frame: Any, target: tuple[float, float] = (0.0, 3.0)) -> tuple[float, float]:
    """The PD hover controller of `tests/test_control.py`: thrust holds the height, the flap
    tilts the vehicle towards the target."""
    x, xdot, z, zdot, theta, thetadot = frame["state"]
    mass, g, inertia, k_tau = params
    thrust = mass * (g + 4.0 * (target[1] - z) - 4.0 * zdot) / math.cos(theta)
    theta_ref = max(-0.3, min(0.3, -(1.0 * (x - target[0]) + 2.0 * xdot) / g))
    flap = inertia * (25.0 * (theta - theta_ref) + 10.0 * thetadot) / (k_tau * thrust)
    return thrust, flap


def timed(work: Callable[[], Any], repeats: int) -> list[float]:
    """Wall-clock seconds of `repeats` calls of `work`."""
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        out.append(time.perf_counter() - start)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=500, help="draws per plan in the sweep (default 500: 1000 runs)")
    parser.add_argument("--jobs", type=int, default=None, help="sweep threads (default one per core)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}, {os.cpu_count()} cores")

    paper = dfmav.Scenario.load(ROOT / "scenarios" / "paper_dock_undock.toml")
    ticks = len(dfmav.run(paper))
    runs = timed(lambda: dfmav.run(paper), args.repeats)
    print(f"one paper run ({ticks} ticks, arrays included): median {statistics.median(runs) * 1e3:.0f} ms, "
          f"min {min(runs) * 1e3:.0f} ms ({args.repeats} runs)")

    hover = dfmav.Scenario.load(ROOT / "scenarios" / "hover.toml")
    params = tuple(hover.get(f"vehicle.{k}") for k in ("mass", "gravity", "inertia", "flap_torque_gain"))

    def python_controller() -> None:
        sim = dfmav.Simulator(hover, controller="external")
        while not sim.done:
            sim.step(*pd_hover(params, sim.sensors()))  # type: ignore[arg-type]

    def builtin_stepped() -> None:
        sim = dfmav.Simulator(hover)
        while not sim.done:
            sim.step()

    hover_ticks = len(dfmav.run(hover))
    for name, work in (("a Python PD controller", python_controller), ("the built-in controller, step() from Python", builtin_stepped)):
        rates = [hover_ticks / s for s in timed(work, args.repeats)]
        print(f"Simulator with {name}: median {statistics.median(rates):,.0f} ticks/s, "
              f"range {min(rates):,.0f}-{max(rates):,.0f} ({hover_ticks} ticks, {args.repeats} runs)")

    base = robustness_base()
    start = time.perf_counter()
    rows = dfmav.sweep(base, ROBUSTNESS, n=args.draws, seed=SEED, jobs=args.jobs)
    elapsed = time.perf_counter() - start
    print(f"sweep of {len(rows)} runs (robustness variations, jobs={args.jobs or os.cpu_count()}): "
          f"{elapsed:.1f} s, {len(rows) / elapsed:.0f} runs/s")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
