#!/usr/bin/env python3
"""Issue 19's bumpless-switch measures over the walls 4.90, 4.91, ..., 5.10 m, for the paper and
the robust scenarios: how many dockings are re-hits within 50 ms of a rebound, and the largest
one-tick step of theta* outside the `rotate` phase (the summary's `max_step_theta_ref`).
Run from the project root after `cargo build --release`: `python3 scripts/rehits.py`."""
import json
import math
import os
import subprocess
import tempfile

BIN = os.environ.get("DFMAV", "target/release/dfmav")
WINDOW = 0.050


def measure(scenario):
    rehits, worst, faults = [], 0.0, []
    with tempfile.TemporaryDirectory() as tmp:
        summary = os.path.join(tmp, "summary.json")
        for k in range(21):
            wall = round(4.90 + 0.01 * k, 2)
            subprocess.run(
                [BIN, "run", f"scenarios/{scenario}.toml", "--no-log", "-q", "--force",
                 "--set", f"vehicle.wall_position={wall:.2f}", "--summary-json", summary],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
            with open(summary) as f:
                s = json.load(f)
            contacts = sorted([(i["t"], i["kind"]) for i in s["impacts"]]
                              + [(r["t"], "rest") for r in s["rests"]])
            rebound = None
            for t, kind in contacts:
                if kind == "elastic":
                    rebound = t
                elif rebound is not None and t - rebound <= WINDOW:
                    rehits.append((wall, round((t - rebound) * 1e3, 2)))
            steps = [p["max_step_theta_ref"] for p in s["phases"] if p["phase"] != "rotate"]
            worst = max([worst] + steps)
            if s["faults"]:
                faults.append((wall, [f["kind"] for f in s["faults"]]))
    return rehits, worst, faults


for scenario in ("paper_dock_undock", "robust_dock"):
    rehits, worst, faults = measure(scenario)
    print(f"{scenario}: {len(rehits)} of 21 walls dock as a re-hit within 50 ms of a rebound "
          f"(wall m, ms after it: {rehits}); largest theta* step outside rotate "
          f"{math.degrees(worst):.2f} deg; faults {faults}")
