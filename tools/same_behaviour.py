"""Show that a refactoring changed no result: the same runs on two versions of the code.

    python tools/same_behaviour.py --before DIR [--keep WORK]

``DIR`` is a checkout of the earlier version (``git worktree add DIR COMMIT``; remove it
afterwards with ``git worktree remove DIR``). Each version runs in its own interpreter
with its tree first on ``sys.path``, so the two never share a module. Compared:

1. the default scene (``fe-frog run``, every file it writes), and case 4 on the modal
   model: ``timeseries.csv`` equal as parsed numbers (a CSV writer may print a float
   differently, never a different float), ``summary.json`` equal but for timings and
   provenance, the same files, the same stderr but for timings;
2. a checkpoint written by the earlier version, continued by this one
   (``--restart``): the continued series equals this version's straight run;
3. a sweep directory written by the earlier version, resumed by this one
   (``fe-frog sweep --resume``): nothing recomputed, the table unchanged.

Exit status 0 when everything agrees, 1 otherwise, with a line per difference.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
#: summary keys that differ between any two runs of the same code
VOLATILE = {"timing", "provenance", "restarted_from", "scene_source", "cost_fraction",
            "seconds", "wall_s", "invocation"}
#: timings printed on stderr ("in 2.31 s", "12 ms")
TIMING = re.compile(r"\d+(\.\d+)?\s*(s|ms|µs)\b")

SWEEP = """\
[sweep]
model = "modal"
format = "csv"
[sweep.set]
modes = 8
dt = 5e-3
tau_end = 20.0
[sweep.grid]
eps1 = [480.0, 620.0]
"""


def fe_frog(tree: Path, args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """``fe-frog ARGS`` run from the code in ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "FE_FROG_NO_WORKER": ""}
    code = "import sys; from fe_frog.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-W", "ignore::DeprecationWarning", "-c", code,
                           *args], cwd=cwd, env=env, capture_output=True, text=True)  # fmt: skip


def _value(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def numbers(path: Path, drop: tuple[str, ...] = ()) -> tuple[list[str], list[list]]:
    """The header and the rows of a CSV file, numbers parsed; columns ``drop`` left out."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    keep = [i for i, name in enumerate(rows[0]) if name not in drop]
    return [rows[0][i] for i in keep], [[_value(r[i]) for i in keep] for r in rows[1:]]


def strip(value):
    """A summary (or part of one) without what differs between two runs of the same code."""
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def compare_runs(a: Path, b: Path, what: str, errors: list[str]) -> None:
    """Record every difference between two run directories."""
    fa = sorted(p.name for p in a.iterdir())
    fb = sorted(p.name for p in b.iterdir())
    if fa != fb:
        errors.append(f"{what}: files differ: {sorted(set(fa) ^ set(fb))}")
    ha, ra = numbers(a / "timeseries.csv")
    hb, rb = numbers(b / "timeseries.csv")
    if ha != hb:
        errors.append(f"{what}: CSV headers differ")
    elif ra != rb:
        bad = next(i for i, (x, y) in enumerate(zip(ra, rb, strict=False)) if x != y) \
            if len(ra) == len(rb) else f"{len(ra)} vs {len(rb)} rows"  # fmt: skip
        errors.append(f"{what}: timeseries.csv differs (first at row {bad})")
    sa = strip(json.loads((a / "summary.json").read_text()))
    sb = strip(json.loads((b / "summary.json").read_text()))
    for k in sorted(set(sa) | set(sb)):
        if sa.get(k) != sb.get(k):
            errors.append(f"{what}: summary.json differs in {k!r}")


def main(argv: list[str] | None = None) -> int:
    """Run the comparisons; print what agrees and what does not."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, type=Path, help="checkout of the old version")
    ap.add_argument("--keep", type=Path, help="keep the runs in this folder")
    args = ap.parse_args(argv)
    old, new = args.before.resolve(), HERE
    work = Path(args.keep or tempfile.mkdtemp(prefix="same_behaviour_")).resolve()
    work.mkdir(parents=True, exist_ok=True)
    errors: list[str] = []
    runs = {
        "default scene": ["run"],
        "case 4, modal": ["run", "case4", "--set", 'model="modal"', "--set", "tau_end=40"],
    }
    for what, cmd in runs.items():
        tag = what.replace(" ", "_").replace(",", "")
        out = {}
        for name, tree in (("before", old), ("after", new)):
            out[name] = work / f"{tag}_{name}"
            shutil.rmtree(out[name], ignore_errors=True)
            r = fe_frog(tree, [*cmd, "--out", str(out[name]), "--no-progress"], work)
            if r.returncode:
                errors.append(f"{what} ({name}): exit {r.returncode}: {r.stderr[-400:]}")
            out[name + "_err"] = TIMING.sub("T", r.stderr)
        if not any(e.startswith(what) for e in errors):
            compare_runs(out["before"], out["after"], what, errors)
            if out["before_err"] != out["after_err"]:
                errors.append(f"{what}: stderr differs:\n{out['before_err']}\n---\n"
                              f"{out['after_err']}")  # fmt: skip
        print(f"{what}: {'same' if not any(e.startswith(what) for e in errors) else 'DIFFERS'}")

    # a checkpoint of the old version, continued by the new one
    base = ["run", "case4", "--set", 'model="modal"', "--no-progress"]
    ck, straight = work / "restart_old", work / "restart_straight"
    for d in (ck, straight):
        shutil.rmtree(d, ignore_errors=True)
    r1 = fe_frog(old, [*base, "--set", "tau_end=20", "--out", str(ck)], work)
    r2 = fe_frog(new, [*base, "--set", "tau_end=40", "--out", str(ck),
                       "--restart", str(ck / "checkpoint.npz")], work)  # fmt: skip
    r3 = fe_frog(new, [*base, "--set", "tau_end=40", "--out", str(straight)], work)
    n0 = len(errors)
    for r, name in ((r1, "old run"), (r2, "new restart"), (r3, "new straight run")):
        if r.returncode:
            errors.append(f"restart across versions: {name}: exit {r.returncode}: "
                          f"{r.stderr[-400:]}")  # fmt: skip
    if len(errors) == n0 and numbers(ck / "timeseries.csv") != numbers(straight / "timeseries.csv"):
        errors.append("restart across versions: the continued series differs from the straight run")
    print(f"checkpoint of the old version restarted: {'same' if len(errors) == n0 else 'DIFFERS'}")

    # a sweep directory of the old version, resumed by the new one
    spec = work / "sweep.toml"
    spec.write_text(SWEEP)
    sw = work / "sweep_old"
    shutil.rmtree(sw, ignore_errors=True)
    n0 = len(errors)
    r1 = fe_frog(old, ["sweep", str(spec), "--out", str(sw), "--no-progress"], work)
    tables = sorted(sw.glob("*.csv")) if sw.is_dir() else []
    drop = ("wall_s", "solve_s", "seconds", "invocation")
    before = {p.name: numbers(p, drop) for p in tables}
    r2 = fe_frog(new, ["sweep", str(spec), "--out", str(sw), "--resume", "--no-progress"], work)
    for r, name in ((r1, "old sweep"), (r2, "new --resume")):
        if r.returncode:
            errors.append(f"sweep across versions: {name}: exit {r.returncode}: "
                          f"{r.stderr[-400:]}")  # fmt: skip
    after = {p.name: numbers(p, drop) for p in sorted(sw.glob("*.csv"))} if sw.is_dir() else {}
    if len(errors) == n0 and (not before or before != after):
        errors.append(f"sweep across versions: tables {sorted(before)} changed on --resume")
    print(f"sweep of the old version resumed: {'same' if len(errors) == n0 else 'DIFFERS'}")

    for e in errors:
        print("difference:", e)
    print(f"runs in {work}" if args.keep else "")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
