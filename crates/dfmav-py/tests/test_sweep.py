"""`dfmav.sweep`: the CLI's sweep engine from Python. Rows independent of the job count and of
sharding, the same values as the CLI's CSV, the dict fallback without pandas, clear errors,
the GIL released and Ctrl-C honoured."""

import csv
import math
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT, SCENARIOS, cli
from test_bindings import spin_rate

import dfmav

ENVELOPE = SCENARIOS / "envelope_approach.toml"
FIXED = {"run.duration": 9.0, "wind.turbulence_time": 0.3}

# Short envelope approaches with drawn walls, winds and noise; the second speed limit trips a
# fault (status `failed`) and the wide normal draw of the mass lands below a flyable mass in
# some runs (status `invalid`, empty outcome cells): every kind of row and every kind of variation.
VARIATIONS = {
    "plan.phase[1].law.until_rate": {"grid": [0.3, 0.45]},
    "controller.limits.speed": {"grid": [50.0, 0.05]},
    "vehicle.wall_position": {"uniform": (4.95, 5.05)},
    "wind.turbulence": {"uniform": [0.0, 0.1]},
    "vehicle.mass": {"normal": (1.5, 1.0)},
    "run.rebound": {"choice": ["paper", "translational"]},
}
DRAWS, SEED = 3, 7

# The same sweep as a sweep file for the CLI.
SWEEP_FILE = """
seed = 7
draws = 3
set = ["run.duration=9.0", "wind.turbulence_time=0.3"]
[[vary]]
key = "plan.phase[1].law.until_rate"
grid = [0.3, 0.45]
[[vary]]
key = "controller.limits.speed"
grid = [50.0, 0.05]
[[vary]]
key = "vehicle.wall_position"
uniform = [4.95, 5.05]
[[vary]]
key = "wind.turbulence"
uniform = [0.0, 0.1]
[[vary]]
key = "vehicle.mass"
normal = [1.5, 1.0]
[[vary]]
key = "run.rebound"
choice = ["paper", "translational"]
"""


@pytest.fixture(scope="module")
def base():
    return dfmav.Scenario.load(ENVELOPE).with_overrides(FIXED)


@pytest.fixture(scope="module")
def rows(base):
    return dfmav.sweep(base, VARIATIONS, n=DRAWS, seed=SEED, jobs=1)


def test_jobs_and_shards_do_not_change_the_rows(base, rows):
    assert isinstance(rows, pd.DataFrame)
    assert len(rows) == 2 * 2 * DRAWS
    assert list(rows["run"]) == list(range(len(rows)))
    assert set(rows["status"]) >= {"ok", "failed", "invalid"}, rows["status"]
    pd.testing.assert_frame_equal(dfmav.sweep(base, VARIATIONS, n=DRAWS, seed=SEED, jobs=2), rows)
    parts = [dfmav.sweep(base, VARIATIONS, n=DRAWS, seed=SEED, shard=(k, 3)) for k in range(3)]
    assert [list(p["run"]) for p in parts] == [list(range(k, 12, 3)) for k in range(3)]
    merged = pd.concat(parts).sort_values("run").reset_index(drop=True)
    pd.testing.assert_frame_equal(merged, rows)
    other = dfmav.sweep(base, VARIATIONS, n=DRAWS, seed=SEED + 1, jobs=1)
    assert not np.array_equal(other["vehicle.wall_position"], rows["vehicle.wall_position"])


def cell(value):
    """A `dfmav.sweep` value as the CLI's CSV cell reads back: numbers by value, NaN empty."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return None if math.isnan(value) else float(value)
    return value


def test_the_values_are_the_clis_csv(tmp_path, rows):
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text(f"scenario = {str(ENVELOPE)!r}\n{SWEEP_FILE}")
    out = tmp_path / "s.csv"
    done = subprocess.run([cli(), "sweep", str(sweep_file), "-o", str(out), "-j", "2", "--quiet"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    with out.open(newline="") as f:
        table = list(csv.reader(f))
    header, records = table[0], table[1:]
    assert header == list(rows.columns)
    assert len(records) == len(rows)
    empty_rows = 0
    for record, (_, row) in zip(records, rows.iterrows()):
        ran = record[header.index("status")] in ("ok", "failed")
        empty_rows += not ran
        for name, text, value in zip(header, record, row):
            kind = rows[name].dtype
            if text == "":
                # An empty cell: NaN, 0, False or "" (documented in dfmav.sweep's docstring).
                expected = {"f": None, "i": 0, "b": "false"}.get(kind.kind, "")
                assert cell(value) == expected, (name, value)
            elif kind.kind == "f":
                assert float(text) == value, (name, text, value)
            elif kind.kind in "iu":
                assert int(text) == value, (name, text, value)
            else:
                assert text == cell(value), (name, text, value)
    assert empty_rows > 0


def test_without_pandas_a_dict_of_numpy_arrays(base, rows, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # `import pandas` raises ImportError
    table = dfmav.sweep(base, VARIATIONS, n=DRAWS, seed=SEED, jobs=2)
    assert isinstance(table, dict)
    assert list(table) == list(rows.columns)
    for name, column in table.items():
        assert isinstance(column, np.ndarray) and column.shape == (len(rows),), name
        np.testing.assert_array_equal(column, rows[name].to_numpy(), err_msg=name)
    assert table["impacts"].dtype == np.int64 and table["docked_first_contact"].dtype == np.bool_
    assert table["end_time"].dtype == np.float64 and table["status"].dtype == object


def test_value_columns_keep_their_types(base):
    table = dfmav.sweep(base.with_overrides({"run.duration": 0.5}), {
        "run.seed": {"grid": [1, 2]},
        "vehicle.wall_position": {"grid": [5, 5.1]},
        "run.fidelity": {"choice": ["paper", "rigid"]},
    })
    assert table["run.seed"].dtype == np.int64 and list(table["run.seed"]) == [1, 1, 2, 2]
    assert table["vehicle.wall_position"].dtype == np.float64
    assert set(table["run.fidelity"]) <= {"paper", "rigid"}


def test_bad_variations_raise_clear_exceptions(base):
    def sweep(variations, **options):
        return dfmav.sweep(base, variations, **options)

    with pytest.raises(dfmav.ScenarioError, match="vehicle.masss") as e:
        sweep({"vehicle.masss": {"grid": [1.0]}})
    assert e.value.key == "vehicle.masss" and "variations" in str(e.value)
    with pytest.raises(dfmav.ScenarioError, match="vehicle.mass") as e:
        sweep({"vehicle.mass": {"uniform": (-1.0, 2.0)}})  # the low end is out of range
    assert e.value.key == "vehicle.mass"
    with pytest.raises(dfmav.ScenarioError, match="run.fidelity"):
        sweep({"run.fidelity": {"grid": [3.5]}})  # a number for a string key
    with pytest.raises(ValueError, match="empty"):
        sweep({"vehicle.mass": {"grid": []}})
    with pytest.raises(ValueError, match="low <= high"):
        sweep({"vehicle.mass": {"uniform": (2.0, 1.0)}})
    with pytest.raises(ValueError, match="deviation"):
        sweep({"vehicle.mass": {"normal": (1.5, -0.1)}})
    with pytest.raises(ValueError, match='unknown entry "grdi"'):
        sweep({"vehicle.mass": {"grdi": [1.0]}})
    with pytest.raises(ValueError, match="exactly one"):
        sweep({"vehicle.mass": {"grid": [1.0], "uniform": (1.0, 2.0)}})
    with pytest.raises(ValueError, match="must have 2 entries"):
        sweep({"vehicle.mass": {"uniform": (1.0, 2.0, 3.0)}})
    with pytest.raises(ValueError, match="dotted|key"):
        sweep({"vehicle..mass": {"grid": [1.0]}})
    with pytest.raises(TypeError, match="dict"):
        sweep({"vehicle.mass": [1.0, 2.0]})
    with pytest.raises(TypeError, match="dict"):
        sweep([("vehicle.mass", {"grid": [1.0]})])
    with pytest.raises(TypeError, match="list"):
        sweep({"vehicle.mass": {"grid": 1.0}})
    with pytest.raises(TypeError, match="object"):
        sweep({"vehicle.mass": {"grid": [object()]}})
    with pytest.raises(TypeError, match="numbers"):
        sweep({"vehicle.mass": {"uniform": ("a", "b")}})
    with pytest.raises(ValueError, match="n must be at least 1"):
        sweep({}, n=0)
    with pytest.raises(ValueError, match="more than 10000000"):
        sweep({"vehicle.mass": {"grid": [1.0, 2.0]}}, n=10**7)
    with pytest.raises(TypeError, match="n must be an int"):
        sweep({}, n=2.5)
    with pytest.raises(ValueError, match="jobs must be at least 1"):
        sweep({}, jobs=0)
    # The CLI's limits (issue 18, item 19): a sane number of threads, the spread checked.
    with pytest.raises(ValueError, match="at most"):
        sweep({}, jobs=10**6)
    with pytest.raises(ValueError, match="vehicle.wall_position"):
        sweep({"vehicle.wall_position": {"normal": (5.0, 4e307)}})
    with pytest.raises(ValueError, match="seed"):
        sweep({}, seed=-1)
    with pytest.raises(ValueError, match="shard"):
        sweep({}, shard=(2, 2))


def test_the_sweep_releases_the_gil(base):
    result = {}
    idle = spin_rate(lambda: time.sleep(0.4))
    busy = spin_rate(lambda: result.setdefault("rows", dfmav.sweep(base, {}, n=8, jobs=1)))
    assert len(result["rows"]) == 8
    assert busy > 0.1 * idle, (busy, idle)


def test_ctrl_c_stops_a_sweep_promptly():
    # A sweep of about a minute on one thread, interrupted once it runs. Python installs its
    # Ctrl-C handler only when it starts with SIGINT at its default, and a suite started in the
    # background from a script (`./scripts/test.sh &`) hands its children SIGINT ignored: the
    # child installs the handler a terminal's Ctrl-C finds.
    script = textwrap.dedent(f"""
        import signal, sys, dfmav
        signal.signal(signal.SIGINT, signal.default_int_handler)
        base = dfmav.Scenario.load({str(SCENARIOS / "paper_dock_undock.toml")!r})
        print("running", flush=True)
        try:
            dfmav.sweep(base, {{"vehicle.wall_position": {{"uniform": (4.9, 5.1)}}}}, n=1000, jobs=1)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(3)
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "running"
        time.sleep(1.0)
        sent = time.perf_counter()
        child.send_signal(signal.SIGINT)
        out, _ = child.communicate(timeout=30)
        elapsed = time.perf_counter() - sent
    finally:
        child.kill()
    assert child.returncode == 3 and "interrupted" in out, (child.returncode, out)
    assert elapsed < 5.0, elapsed
