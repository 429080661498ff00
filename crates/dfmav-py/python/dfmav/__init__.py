"""dfmav: simulate a ducted-fan MAV that docks with a wall (Rust core, PyO3 bindings).

- ``Scenario``: load, override (the CLI's ``--set`` paths), inspect, pickle;
- ``run(scenario, log=None) -> Run``: a whole run, every tick as NumPy arrays;
- ``Simulator``: step a run one controller period at a time, with a controller in Python;
- ``FlightComputer``: the Rust controller against a plant in Python;
- ``ScenarioError``: a ``ValueError`` that says where the problem is.

See ``docs/python.md``.
"""

from .dfmav import FlightComputer, Run, Scenario, ScenarioError, Simulator, run, version

__all__ = ["FlightComputer", "Run", "Scenario", "ScenarioError", "Simulator", "run", "version"]
