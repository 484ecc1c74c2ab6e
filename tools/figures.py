"""The figure gallery (make figures): the paper's Figs. 3-8 and what it lacks, from the code.

    python tools/figures.py [--out docs/img] [--quick]

Figs. 3-5 come from the linear analysis (fe_frog.analysis.stability_figures). Figs. 6-8 are FE
transients of case 4 from rest at the default discretization (64 P1 cells, BDF2,
dt = 2e-3), which docs/verification.md shows converged to 1e-6 in the period and
2e-4 in the amplitudes. The bifurcation diagram, the regime map and the 1-D/2-D
pressure comparison are drawn when their modules are present.
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fe_frog.analysis.diagnostics import diagnose
from fe_frog.config.scene import Scene
from fe_frog.output.plotting import new_figure

ROOT = Path(__file__).resolve().parents[1]
#: the figures docs/gallery.md (and the README) show; `make figures` fails when one is not drawn
GALLERY = (
    "default_timeseries.png", "fig3_stationary.png", "fig4_eps_tilde.png", "fig5a_period.png",
    "fig5b_v_st.png", "fig6_velocity_friction.png", "fig7_pressure_temperature.png",
    "fig8_periodic_orbit.png", "bifurcation.png", "regime_map.png", "plate_1d_vs_2d.png",
    "plate2d_aspect.png",
)  # fmt: skip
EPS1 = (800.0, 586.5, 400.0)  # curves 1, 2, 3 of Figs. 6-7


def transient(eps1: float, tau_end: float) -> dict[str, np.ndarray]:
    from fe_frog.models.fe.problem import FrogSlider1D

    sc = Scene.default([("eps1", eps1), ("tau_end", tau_end), ("outputs", ["series"])])
    pb = FrogSlider1D(MPI.COMM_SELF, sc)
    keys = ("tau", "z", "zdot", "p", "theta_wall", "friction_force")
    rows = np.array([[getattr(i, k) for k in keys] for i in pb.evolve()])
    pb.destroy()
    return {k: rows[:, j] for j, k in enumerate(keys)}


def default_scene(out: Path, work: Path) -> Path:
    """The default scene's picture (gallery, README): ``fe-frog run``'s own timeseries.png."""
    from fe_frog.run import run_scene

    run_scene(MPI.COMM_SELF, Scene.default(), work, progress=False)
    target = out / "default_timeseries.png"
    target.write_bytes((work / "timeseries.png").read_bytes())
    return target


def figs_6_7(runs: dict, out: Path) -> list[Path]:
    paths = []
    for name, panels in (
        ("fig6_velocity_friction.png", (("zdot", "velocity ż"),
                                        ("friction_force", "friction ε1 F(ż) p"))),
        ("fig7_pressure_temperature.png", (("p", "contact pressure p"),
                                           ("theta_wall", "temperature θ(±1, τ)"))),
    ):  # fmt: skip
        fig = new_figure(figsize=(9, 6.5), constrained_layout=True)
        axes = fig.subplots(2, 1, sharex=True)
        for ax, (key, label) in zip(axes, panels, strict=True):
            for k, eps1 in enumerate(EPS1):
                r = runs[eps1]
                ax.plot(r["tau"], r[key], lw=1.1, label=f"{k + 1}: ε1 = {eps1:g}")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8, loc="upper right")
        axes[-1].set_xlabel("τ")
        fig.suptitle(f"case 4 (m0 = 0.14, Bi = 5) from rest: {name.split('_')[0]} of the paper",
                     fontsize=10)  # fmt: skip
        fig.savefig(out / name, dpi=110)
        paths.append(out / name)
    return paths


def fig_8(run: dict, out: Path) -> Path:
    d = diagnose(run["tau"], run["zdot"], run["p"], run["theta_wall"])
    T = d["period"]
    t_end = run["tau"][-1]
    if T is None:
        raise SystemExit(f"fig 8: no periodic orbit found up to tau = {t_end:g} ({d['regime']})")
    m = run["tau"] >= t_end - 2 * T
    t = run["tau"][m] - (t_end - 2 * T)
    fig = new_figure(figsize=(12, 6.5), constrained_layout=True)
    axes = fig.subplots(2, 3)
    z = run["z"][m] - run["z"][m][0]
    series = [("z − z(τ0)", z), ("velocity ż", run["zdot"][m]), ("pressure p", run["p"][m]),
              ("temperature θ(±1)", run["theta_wall"][m]),
              ("friction ε1 F(ż) p", run["friction_force"][m])]  # fmt: skip
    for ax, (label, y) in zip(axes.flat, series, strict=False):
        ax.plot(t, y, lw=1.2)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("τ − τ0")
        ax.grid(alpha=0.3)
    ax = axes.flat[5]
    ax.plot(run["p"][m], run["zdot"][m], lw=1.2, color="C3")
    ax.set_xlabel("p")
    ax.set_ylabel("ż")
    ax.set_title("orbit in the (p, ż) plane", fontsize=9)
    ax.grid(alpha=0.3)
    fig.suptitle(f"Fig. 8: two periods of the stick-slip orbit, ε1 = 800, T = {T:.4f}",
                 fontsize=10)  # fmt: skip
    path = out / "fig8_periodic_orbit.png"
    fig.savefig(path, dpi=110)
    return path


def fig_plate(out: Path, tau_end: float) -> Path:
    """p(τ) and ż(τ) of case 4: the 1-D model against 2-D plates with constrained and free ends.

    Constrained ends recover eq. (9) and the 1-D stick-slip; free ends build only
    (1 − 2ν)/(1 − ν) = 0.571 of the pressure (paper notes §14), and the plate slides steadily.
    """
    from fe_frog.studies.verification import _run_to_end

    cases = [("1-D (eq. 9)", [("model", "fe"), ("cells", 32)]),
             ("2-D, H/L = 4, ends constrained", [("model", "plate2d"), ("ends", "constrained")]),
             ("2-D, H/L = 4, ends free", [("model", "plate2d"), ("ends", "free")])]
    plate = [("plate_mesh", "structured"), ("cells", 16), ("mesh_nz", 32), ("aspect", 4.0),
             ("contact", "bilateral")]
    fig = new_figure(figsize=(9, 6), constrained_layout=True)
    axes = fig.subplots(2, 1, sharex=True)
    for label, keys in cases:
        extra = plate if keys[0][1] == "plate2d" else []
        sc = Scene.default([("tau_end", tau_end), ("outputs", ["series"]), *keys, *extra])
        pb, rows = _run_to_end(MPI.COMM_SELF, sc)
        pb.destroy()
        axes[0].plot(rows[:, 0], rows[:, 3], lw=1.1, label=label)
        axes[1].plot(rows[:, 0], rows[:, 2], lw=1.1, label=label)
    axes[0].set_ylabel("mean contact pressure p̄")
    axes[1].set_ylabel("velocity ż")
    axes[1].set_xlabel("τ")
    axes[0].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("case 4, ε1 = 800: the 1-D model against a 2-D plate (plane strain)",
                 fontsize=10)  # fmt: skip
    path = out / "plate_1d_vs_2d.png"
    fig.savefig(path, dpi=110)
    return path


def optional(module: str, func: str, out: Path, **kw) -> list[Path]:
    """Call module.func(out, **kw) if it exists; returns the paths it reports."""
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        print(f"  {module}: cannot be imported ({exc})")
        return []
    fn = getattr(mod, func, None)
    if fn is None:
        print(f"  {module}.{func}: not available")
        return []
    res = fn(out, **kw)
    if isinstance(res, dict):  # {name: path}, or {"paths": {name: path}, ...}
        res = res.get("paths", res)
        vals = res.values() if isinstance(res, dict) else res
    else:
        vals = res or []
    return [Path(p) for p in vals if str(p).endswith(".png")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "img"))
    ap.add_argument("--quick", action="store_true", help="short transients (smoke test)")
    ap.add_argument("--work", default=None, help="sweeps and caches (default "
                    "results/figures; quick: results/figures-quick)")  # fmt: skip
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    made = []
    from fe_frog.analysis.stability_figures import make_figures

    made += [Path(p) for p in make_figures(out).values() if str(p).endswith(".png")]
    tau_end = 60.0  # also in quick mode: the regime detection needs the cycles (about 4 s)
    runs = {eps1: transient(eps1, tau_end) for eps1 in EPS1}
    made += figs_6_7(runs, out)
    made.append(fig_8(runs[800.0], out))
    made.append(fig_plate(out, 12.0 if args.quick else 40.0))
    # bifurcation diagram and regime map: their sweeps and caches live in the work dir
    work = Path(args.work) if args.work else ROOT / "results" / (
        "figures-quick" if args.quick else "figures"
    )  # quick and full runs keep separate caches (a sweep directory holds one sweep)
    made.append(default_scene(out, work / "default"))
    for func in ("bifurcation_diagram", "regime_map"):
        for p in optional("fe_frog.studies.bifurcation", func, work / func, quick=args.quick):
            target = out / p.name
            target.write_bytes(p.read_bytes())
            made.append(target)
    aspect = work / "plate2d_aspect"
    res = subprocess.run([sys.executable, str(ROOT / "demos" / "plate2d_aspect.py"), "--out",
                          str(aspect)], capture_output=True, text=True)  # fmt: skip
    if res.returncode == 0 and (aspect / "aspect.png").is_file():
        (out / "plate2d_aspect.png").write_bytes((aspect / "aspect.png").read_bytes())
        made.append(out / "plate2d_aspect.png")
    else:
        print(f"  plate2d_aspect failed: {res.stderr[-500:]}")
    for p in made:
        print(f"wrote {p}")
    print(f"{len(made)} figures in {time.perf_counter() - t0:.0f} s")
    missing = sorted(set(GALLERY) - {p.name for p in made})
    if missing:  # a figure docs/gallery.md shows was not drawn: fail `make figures`
        sys.exit(f"make figures: not drawn: {', '.join(missing)}")


if __name__ == "__main__":
    main()
