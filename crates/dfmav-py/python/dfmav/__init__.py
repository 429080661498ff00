"""dfmav: simulate a ducted-fan MAV that docks with a wall (Rust core, PyO3 bindings)."""

from .dfmav import check_scenario, run_scenario, version

__all__ = ["check_scenario", "run_scenario", "version"]
