"""Run every benchmark in benchmarks/ and collect their tables in results/benchmarks/.

    python benchmarks/run_all.py [--quick] [--only NAME ...]

Each benchmark prints its own table and compares against its baseline in the same
run; this script only runs them one after another (never in parallel: they time).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHMARKS = [
    "bench_core.py", "accuracy_vs_cost.py", "plate2d_scaling.py", "error_estimate_cost.py",
    "plots.py",
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="pass --quick to every benchmark")
    ap.add_argument("--only", nargs="*", default=None, help="benchmark file names to run")
    args = ap.parse_args()
    failed = []
    for name in args.only or BENCHMARKS:
        path = HERE / name
        if not path.is_file():
            print(f"== {name}: not present, skipped")
            continue
        print(f"== {name}", flush=True)
        t0 = time.perf_counter()
        cmd = [sys.executable, str(path), *(["--quick"] if args.quick else [])]
        res = subprocess.run(cmd)
        print(f"== {name}: exit {res.returncode} after {time.perf_counter() - t0:.0f} s")
        if res.returncode:
            failed.append(name)
    if failed:
        print("failed: " + ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
