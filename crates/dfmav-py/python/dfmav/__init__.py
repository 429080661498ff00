"""dfmav: simulate a ducted-fan MAV that docks with a wall (Rust core, PyO3 bindings).

- ``Scenario``: load, override (the CLI's ``--set`` paths), inspect, pickle;
- ``run(scenario, log=None) -> Run``: a whole run, every tick as NumPy arrays;
- ``Simulator``: step a run one controller period at a time, with a controller in Python;
- ``FlightComputer``: the Rust controller against a plant in Python;
- ``read_log(path) -> Run``: a log written by the CLI or by Python, read back;
- ``sweep(base, variations, n=None, seed=0, jobs=None)``: the CLI's sweep engine, rows as a DataFrame;
- ``ScenarioError``: a ``ValueError`` that says where the problem is.

See ``docs/python.md``.
"""

from .dfmav import FlightComputer, Run, Scenario, ScenarioError, Simulator, _schema_fields, read_log, run, sweep, version

__all__ = ["FlightComputer", "Run", "Scenario", "ScenarioError", "Simulator", "read_log", "run", "sweep", "version"]
