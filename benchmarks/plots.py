"""The run's three PNGs drawn by each plotter (``output.plotter``): import and drawing time.

    python benchmarks/plots.py [--repeat N] [--tau-end T] [--quick]

One run of the default scene (``fe-frog run --set tau_end=T``, default 60) gives the
series and fields; then, for each plotter, ``--repeat`` fresh processes (medians) each

* import the backend (Pillow, or Matplotlib's Figure and Agg canvas, with the module);
* draw timeseries.png, phase.png and fields.png one after the other, twice: the first
  time (cold: fonts loaded, caches filled) and again (warm);
* draw the three with :func:`fe_frog.output.plotting.plot_run` from the full series
  (decimation and the fields' read included), warm: in this process (``plot_run``), and
  as the run's worker does (``plot_run forked``: two in forked children while the
  process draws the third): the plots' share of a run's critical path after the solve.

Both plotters draw the same decimated series in the same run. Prints a table (and writes
results/benchmarks/plots.md); the last row is matplotlib / pillow.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("timeseries", "phase", "fields")

_CHILD = r"""
import json, shutil, sys, time
from pathlib import Path
import numpy as np
from fe_frog.output.series import load_run
from fe_frog.output.plotting import decimate, plot_run
run_dir, plotter, out = Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
run = load_run(run_dir)
keys = ("tau", "zdot", "p", "theta_wall", "friction_force", "applied_force", "stick",
        "contact")
full = {k: np.asarray(run.series[k]) for k in keys}
series, summary = decimate(full), run.summary
times, x, th = run.fields("theta")
t0 = time.perf_counter()
if plotter == "matplotlib":
    import matplotlib.figure, matplotlib.backends.backend_agg  # noqa: E401
    import fe_frog.output.plotting_mpl as b
else:
    import PIL.Image, PIL.ImageDraw, PIL.ImageFont  # noqa: E401
    import fe_frog.output.plotting_pil as b
res = {"import": time.perf_counter() - t0}
for tag in ("cold", "warm"):
    for name in ("timeseries", "phase", "fields"):
        t = time.perf_counter()
        if name == "fields":
            b.plot_fields(times, x, th, summary, out / f"{name}.png")
        else:
            getattr(b, f"plot_{name}")(series, summary, out / f"{name}.png")
        res[f"{tag} {name}"] = time.perf_counter() - t
shutil.copy(run_dir / "fields.h5", out / "fields.h5")
summary["scene"]["output"]["plotter"] = plotter
for fork in (False, True):
    t = time.perf_counter()
    drawn = plot_run(out, full, summary, fork=fork)
    res["plot_run forked" if fork else "plot_run"] = time.perf_counter() - t
    assert len(drawn) == 3, drawn
print(json.dumps(res))
"""


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    return env


def _child(run_dir: Path, plotter: str, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    r = subprocess.run([sys.executable, "-c", _CHILD, str(run_dir), plotter, str(out)],
                       capture_output=True, text=True, env=_env(), check=False)  # fmt: skip
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-2000:])
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="fresh processes per plotter")
    ap.add_argument("--tau-end", type=float, default=60.0)
    ap.add_argument("--quick", action="store_true", help="one process per plotter")
    args = ap.parse_args()
    if args.quick:
        args.repeat = 1
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run_dir = tmp / "run"
        cmd = [sys.executable, "-m", "fe_frog.cli", "run", "--no-progress", "--out",
               str(run_dir), "--set", f"tau_end={args.tau_end:g}", "--set", "plots=false"]
        subprocess.run(cmd, check=True, env=_env(), capture_output=True, cwd=ROOT)
        med = {}
        for plotter in ("pillow", "matplotlib"):
            rows = []
            for k in range(args.repeat):  # interleaved would be fairer under load; see load
                rows.append(_child(run_dir, plotter, tmp / f"{plotter}{k}"))
            med[plotter] = {key: statistics.median(r[key] for r in rows) for key in rows[0]}
            keep = ROOT / "results" / "benchmarks" / f"plots_{plotter}"
            keep.mkdir(parents=True, exist_ok=True)
            for name in NAMES:
                shutil.copy(tmp / f"{plotter}0" / f"{name}.png", keep / f"{name}.png")
    cols = ["import", *(f"cold {n}" for n in NAMES), "cold 3 PNGs", *(f"warm {n}" for n in NAMES),
            "warm 3 PNGs", "plot_run", "plot_run forked"]  # fmt: skip
    for m in med.values():
        m["cold 3 PNGs"] = sum(m[f"cold {n}"] for n in NAMES)
        m["warm 3 PNGs"] = sum(m[f"warm {n}"] for n in NAMES)
    lines = ["| plotter | " + " | ".join(cols) + " | import + cold 3 PNGs |",
             "|---|" + "---|" * (len(cols) + 1)]  # fmt: skip
    for plotter, m in med.items():
        lines.append(f"| {plotter} | " + " | ".join(f"{m[c]:.3f}" for c in cols)
                     + f" | {m['import'] + m['cold 3 PNGs']:.3f} |")  # fmt: skip
    p, q = med["pillow"], med["matplotlib"]
    total = (q["import"] + q["cold 3 PNGs"]) / (p["import"] + p["cold 3 PNGs"])
    lines.append("| matplotlib / pillow | " + " | ".join(f"{q[c] / p[c]:.1f}" for c in cols)
                 + f" | {total:.1f} |")  # fmt: skip
    lines += ["", f"seconds, median of {args.repeat} fresh processes each; series of one "
              f"default run to tau_end = {args.tau_end:g}; load average (1 min) at the start "
              f"and the end: {load0:.2f}, {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"]
    text = "\n".join(lines)
    out = ROOT / "results" / "benchmarks"
    (out / "plots.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
