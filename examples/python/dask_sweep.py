"""A sweep fanned out over a dask.distributed cluster, collected into one pandas DataFrame.

    python examples/python/dask_sweep.py                         # a LocalCluster on this machine
    python examples/python/dask_sweep.py tcp://10.0.0.5:8786     # the scheduler of a real cluster
    python examples/python/dask_sweep.py --draws 500 -o out/robustness-dask.csv

The study is the robustness sweep of `sweeps/robustness.toml` (both plans against the same seeded
draws of the wall, the plant, the initial offsets, the wind and the noise), written as the plain
data `dfmav.sweep` takes. The sweep is cut into shards (`shard=(k, parts)`, the CLI's
`--shard`), one task each; a worker runs its shard with `dfmav.sweep` on one thread. What a task
carries is `dfmav.sweep` itself (importable wherever dfmav is installed), the `Scenario` (which
pickles by its TOML text, so workers need no scenario files) and plain data. The rows are the
ones `dfmav.sweep` gives on one machine, whatever the cluster: each run's values and seed depend
only on the sweep and the run's number. `docs/python.md` shows how to start a cluster.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time
from typing import Any, Optional

import pandas as pd
from distributed import Client, LocalCluster, wait

import dfmav

ROOT = pathlib.Path(__file__).resolve().parents[2]

# `sweeps/robustness.toml` as plain data: its fixed `set` overrides, its seed and its
# `[[vary]]` tables in file order.
FIXED = {"wind.turbulence_time": 0.5}
SEED = 20261216
ROBUSTNESS: dict[str, Any] = {
    "plan.builtin": {"grid": ["paper", "robust"]},
    "vehicle.wall_position": {"uniform": (4.9, 5.1)},
    "vehicle.ram_drag": {"uniform": (0.7, 1.3)},
    "vehicle.wall_friction": {"uniform": (4.9, 9.1)},
    "vehicle.coulomb_friction": {"uniform": (0.455, 0.845)},
    "initial.x": {"normal": (0.1, 0.05)},
    "initial.z": {"normal": (2.8, 0.05)},
    "wind.x": {"normal": (0.0, 0.05)},
    "wind.turbulence": {"uniform": (0.0, 0.05)},
    "sensors.noise.x": {"uniform": (0.0, 0.002)},
    "sensors.noise.theta": {"uniform": (0.0, 0.002)},
}


def robustness_base() -> dfmav.Scenario:
    """The robustness sweep's base scenario."""
    return dfmav.Scenario.load(ROOT / "scenarios" / "paper_dock_undock.toml").with_overrides(FIXED)


def distributed_sweep(
    client: Client,
    base: dfmav.Scenario,
    variations: dict[str, Any],
    draws: int,
    seed: int = 0,
    parts: Optional[int] = None,
    timeout: Optional[float] = None,
) -> pd.DataFrame:
    """`dfmav.sweep(base, variations, n=draws, seed=seed)`, its shards run as tasks on the
    cluster of `client` (`parts` shards; default four per worker thread, so a slow worker does
    not hold the end), the rows in run order. `timeout` (s) bounds the wait for the tasks."""
    threads = max(1, sum(client.nthreads().values()))
    parts = parts or 4 * threads
    futures = [
        client.submit(dfmav.sweep, base, variations, draws, seed, 1, shard=(k, parts), pure=False)
        for k in range(parts)
    ]
    done, not_done = wait(futures, timeout=timeout)
    if not_done:
        raise TimeoutError(f"{len(not_done)} of {parts} shards unfinished after {timeout} s")
    frames = client.gather(futures)
    return pd.concat(frames).sort_values("run", kind="stable").reset_index(drop=True)


def local_cluster(workers: int) -> LocalCluster:
    """Worker processes on this machine, one thread each, on the loopback interface (the
    scheduler's HTTP server on a free port)."""
    return LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0"
    )


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("address", nargs="?", help="scheduler address (tcp://HOST:8786); default a LocalCluster")
    parser.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    parser.add_argument("--draws", type=int, default=50, help="draws per plan (default 50; the study file has 1000)")
    parser.add_argument("--parts", type=int, default=None, help="shards (default four per worker thread)")
    parser.add_argument("-o", "--output", type=pathlib.Path, help="write the rows as CSV")
    args = parser.parse_args(argv)
    cluster = None if args.address else local_cluster(args.workers)
    start = time.perf_counter()
    with Client(args.address or cluster) as client:
        print(f"cluster: {client.scheduler.address}, {sum(client.nthreads().values())} worker threads")
        rows = distributed_sweep(client, robustness_base(), ROBUSTNESS, args.draws, SEED, args.parts)
    if cluster is not None:
        cluster.close()
    elapsed = time.perf_counter() - start
    print(f"{len(rows)} runs in {elapsed:.1f} s")
    ok = rows.assign(ok=rows["status"] == "ok").groupby("plan.builtin")[["ok", "docked_first_contact"]].mean()
    print(ok.rename(columns={"ok": "succeeded", "docked_first_contact": "docked on first contact"}).to_string())
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        rows.to_csv(args.output, index=False)
        print(f"rows: {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
