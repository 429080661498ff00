"""`examples/python/dask_sweep.py`: a study fanned out through a LocalCluster of worker
processes gives the rows of `dfmav.sweep` on one machine."""

import importlib.util
import os
import time

import pandas as pd
import pytest
from conftest import ROOT, SCENARIOS

import dfmav

distributed = pytest.importorskip("distributed")


def example():
    spec = importlib.util.spec_from_file_location("dask_sweep", ROOT / "examples" / "python" / "dask_sweep.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_20_run_study_through_two_worker_processes_gives_dfmav_sweeps_rows():
    dask_sweep = example()
    # 2 plans x 10 draws of short envelope approaches with drawn walls, winds and noise.
    base = dfmav.Scenario.load(SCENARIOS / "envelope_approach.toml").with_overrides(
        {"run.duration": 9.0, "wind.turbulence_time": 0.3}
    )
    variations = {
        "plan.phase[1].law.until_rate": {"grid": [0.3, 0.45]},
        "vehicle.wall_position": {"uniform": (4.95, 5.05)},
        "wind.turbulence": {"uniform": (0.0, 0.1)},
        "sensors.noise.x": {"normal": (0.002, 0.0005)},
        "run.rebound": {"choice": ["paper", "translational"]},
    }
    start = time.perf_counter()
    with dask_sweep.local_cluster(2) as cluster, distributed.Client(cluster, timeout=60) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        pids = set(client.run(os.getpid).values())
        rows = dask_sweep.distributed_sweep(client, base, variations, draws=10, seed=5, parts=5, timeout=120)
    assert len(pids) == 2 and os.getpid() not in pids  # two processes, not threads of this one
    assert time.perf_counter() - start < 180
    assert isinstance(rows, pd.DataFrame) and len(rows) == 20
    pd.testing.assert_frame_equal(rows, dfmav.sweep(base, variations, n=10, seed=5))


def test_the_examples_study_is_the_robustness_sweep_file():
    tomllib = pytest.importorskip("tomllib")
    dask_sweep = example()
    study = tomllib.loads((ROOT / "sweeps" / "robustness.toml").read_text())
    assert study["seed"] == dask_sweep.SEED
    assert study["set"] == [f"{k}={v}" for k, v in dask_sweep.FIXED.items()]
    as_file = [{"key": key, **{kind: list(values) for kind, values in spec.items()}}
               for key, spec in dask_sweep.ROBUSTNESS.items()]
    assert as_file == study["vary"]
