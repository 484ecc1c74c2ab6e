"""What the error estimate costs: its companions' time over the run's own solve time.

    python benchmarks/error_estimate_cost.py [--quick] [--repeat N]

Each scene runs through ``fe-frog run`` in-process (the same path as the CLI) with the
estimate on; the table prints the run's solve time, the estimator's time and their
ratio (``cost_fraction``), all measured in the same run. The target (the error-bar
issue): at most 35 % of the solve at default settings. Tables go to
results/benchmarks/error_estimate_cost.{csv,md}.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENES = {
    "default (fe, 64 P1, bdf2)": ["tau_end=40"],
    "fe P2, 8 cells, sdirk2": ["tau_end=40", "degree=2", "cells=8", 'scheme="sdirk2"',
                               "dt=0.03125"],
    "modal M=16, bdf2 (compiled)": ["tau_end=40", 'model="modal"'],
    "fe, set-valued friction": ["tau_end=40", 'friction="set-valued"'],
    "fe, adaptive sdirk2": ["tau_end=40", 'scheme="sdirk2"', "adaptive=true", "rtol=1e-5"],
}


def run_once(sets: list[str]) -> dict:
    from fe_frog.cli import main as cli

    with tempfile.TemporaryDirectory() as tmp:
        args = ["run", "--no-progress", "--out", tmp, "--set", "plots=false"]
        for s in sets:
            args += ["--set", s]
        rc = cli(args)
        summary = json.loads((Path(tmp) / "summary.json").read_text())
    if rc != 0:
        raise RuntimeError(f"fe-frog run {sets} exited {rc}")
    est = summary["error_estimate"]
    return {"solve_s": summary["timing"]["solve_s"], "estimate_s": est.get("seconds", 0.0),
            "reliable": est.get("reliable")}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the default scene only, once")
    ap.add_argument("--repeat", type=int, default=3, help="runs per scene (median)")
    args = ap.parse_args()
    scenes = dict(list(SCENES.items())[:1]) if args.quick else SCENES
    repeat = 1 if args.quick else args.repeat
    rows = []
    for name, sets in scenes.items():
        runs = [run_once(sets) for _ in range(repeat)]
        solve = statistics.median(r["solve_s"] for r in runs)
        est = statistics.median(r["estimate_s"] for r in runs)
        rows.append({"scene": name, "solve_s": solve, "estimate_s": est,
                     "cost_fraction": est / solve, "reliable": runs[0]["reliable"]})  # fmt: skip
    out = ROOT / "results" / "benchmarks"
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "error_estimate_cost.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["| scene | solve [s] | estimate [s] | estimate / solve | reliable |",
             "|---|---|---|---|---|"]  # fmt: skip
    lines += [f"| {r['scene']} | {r['solve_s']:.3f} | {r['estimate_s']:.3f} | "
              f"{r['cost_fraction']:.2f} | {r['reliable']} |" for r in rows]  # fmt: skip
    text = "\n".join(lines)
    (out / "error_estimate_cost.md").write_text(text + "\n")
    print(text)
    default = rows[0]["cost_fraction"]
    print(f"default scene: the estimate costs {100 * default:.0f} % of the solve (target <= 35 %)")
    return 0 if default <= 0.35 else 1


if __name__ == "__main__":
    sys.exit(main())
