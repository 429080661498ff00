"""Shared paths and helpers of the bindings' tests."""

import os
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))


def cli():
    """The `dfmav` CLI that `cargo test` built (the test command runs it first)."""
    for profile in ("debug", "release"):
        path = TARGET / profile / "dfmav"
        if path.exists():
            return str(path)
    raise AssertionError(f"build the CLI first (cargo build): nothing at {TARGET}/{{debug,release}}/dfmav")
