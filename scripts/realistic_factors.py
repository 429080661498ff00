#!/usr/bin/env python3
"""The success rate of each plan against each varied factor of a sweep's results CSV, as the
Markdown table of docs/robustness.md: the runs of each factor split into thirds of its range.

    python3 scripts/realistic_factors.py out/realistic.csv
"""
import csv
import math
import sys

Z = 1.959963984540054


def wilson(ok, n):
    if n == 0:
        return (0.0, 1.0)
    p = ok / n
    d = 1 + Z * Z / n
    c = (p + Z * Z / (2 * n)) / d
    h = Z * math.sqrt(p * (1 - p) / n + Z * Z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def main(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    plans = sorted({r["plan.builtin"] for r in rows})
    skip = {"plan.builtin"}
    first = rows[0]
    start = list(first).index("seed") + 1
    end = list(first).index("status")
    factors = [k for k in list(first)[start:end] if k not in skip]
    print("| factor | groups (thirds of the range, or each value) | "
          + " | ".join(f"`{p}`: goal reached per group" for p in plans) + " |")
    print("|---|---|" + "---|" * len(plans))
    for key in factors:
        values = sorted({float(r[key]) for r in rows})
        if len(values) <= 5:
            groups = [(v, v, f"{v:g}") for v in values]
            member = lambda x, g: x == g[0]
        else:
            low, high = values[0], values[-1]
            width = (high - low) / 3
            groups = [(low + k * width, low + (k + 1) * width, None) for k in range(3)]
            member = lambda x, g: g[0] <= x < g[1] or (g[1] == groups[-1][1] and x == g[1])
        names = " / ".join(g[2] if g[2] else f"{g[0]:.3g}-{g[1]:.3g}" for g in groups)
        cells = []
        for plan in plans:
            parts = []
            for g in groups:
                sel = [r for r in rows if r["plan.builtin"] == plan and member(float(r[key]), g)]
                ok = sum(r["status"] == "ok" for r in sel)
                parts.append(f"{100 * ok / max(1, len(sel)):.1f}")
            cells.append(" / ".join(parts) + " %")
        print(f"| `{key}` | {names} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1])
