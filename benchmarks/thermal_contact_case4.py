"""Each thermal-contact option's effect on the case-4 cycle (docs/thermal-contact.md).

    .venv/bin/python benchmarks/thermal_contact_case4.py [--model fe] [--out DIR]

Runs the built-in scene ``case4`` (m0 = 0.14, Bi = 5, ε1 = 800, τ ∈ [0, 40], BDF2,
dt = 2e-3) once per option with the Python engine, and prints a Markdown table of the
regime, the period and the amplitudes of the tail (``fe_frog.analysis.diagnostics``), the plate's
share of the frictional heat, and the wall ledger's energy residual.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from mpi4py import MPI

from fe_frog.config.scene import Scene
from fe_frog.run import run_scene

#: a second steel as the walls (λ = 21 W/(m K), a = 5.9e-6 m²/s: the plate's own), 1 cm
STEEL_WALL = {"wall": "conducting", "wall_lambda": 21.0, "wall_a": 5.9e-6, "wall_thickness": 0.01}
#: bronze walls (λ = 60 W/(m K), a = 1.8e-5 m²/s), 1 cm
BRONZE_WALL = {"wall": "conducting", "wall_lambda": 60.0, "wall_a": 1.8e-5,
               "wall_thickness": 0.01}  # fmt: skip

OPTIONS = [
    ("the paper (sink walls, Bi = 5, all heat in the plate)", {}),
    ("Bi_contact = 5 (constant = Bi)", {"Bi_contact": 5.0}),
    ("Bi_contact = '5*p**0.95' (h ∝ p^0.95, Mikić)", {"Bi_contact": "5*p**0.95"}),
    ("Bi_contact = '1 + 4*p**0.95' (with a gas floor h(0) = 1)",
     {"Bi_contact": "1 + 4*p**0.95"}),
    ("Bi_contact = table [[0, 1], [1, 5], [3, 8]]",
     {"Bi_contact": [[0.0, 1.0], [1.0, 5.0], [3.0, 8.0]]}),
    ("Bi_gap_law = '0.5/(g + 0.1)' (gas gap)", {"Bi_gap_law": "0.5/(g + 0.1)"}),
    ("heat_partition = 0.8 (sink walls)", {"heat_partition": 0.8}),
    ("heat_partition = 0.5 (sink walls)", {"heat_partition": 0.5}),
    ("conducting steel walls, heat_partition = 1, Bi_contact = 5",
     {**STEEL_WALL, "Bi_contact": 5.0}),
    ("conducting steel walls, heat_partition = 'contact'",
     {**STEEL_WALL, "heat_partition": "contact"}),
    ("conducting bronze walls, heat_partition = 'contact'",
     {**BRONZE_WALL, "heat_partition": "contact"}),
    # the conducting walls' own transient is slow (their far sides start cold): longer runs
    ("conducting steel walls, heat_partition = 1, Bi_contact = 5; τ_end = 120",
     {**STEEL_WALL, "Bi_contact": 5.0, "tau_end": 120.0}),
    ("conducting steel walls, heat_partition = 'contact'; τ_end = 120",
     {**STEEL_WALL, "heat_partition": "contact", "tau_end": 120.0}),
    ("conducting bronze walls, heat_partition = 'contact'; τ_end = 120",
     {**BRONZE_WALL, "heat_partition": "contact", "tau_end": 120.0}),
    # walls that differ (wall_right; fe, and modal with its odd modes): the paper's sink on
    # the left (x = -L), the steel layer on the right (a brake's disc against its pad's
    # backing plate)
    ("left: the paper's sink; right: conducting steel, Bi_contact = 5, heat_partition = 1",
     {"wall_right": {**STEEL_WALL, "Bi_contact": 5.0}}),
    ("left: the paper's sink; right: conducting steel, heat_partition = 'contact'",
     {"wall_right": {**STEEL_WALL, "heat_partition": "contact"}}),
    ("left: the paper's sink; right: conducting steel, Bi_contact = 5; τ_end = 120",
     {"wall_right": {**STEEL_WALL, "Bi_contact": 5.0}, "tau_end": 120.0}),
    ("left: the paper's sink; right: conducting steel, 'contact'; τ_end = 120",
     {"wall_right": {**STEEL_WALL, "heat_partition": "contact"}, "tau_end": 120.0}),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="fe", choices=["fe", "modal", "lumped"])
    ap.add_argument("--only", type=int, nargs="*", help="run only these rows (0-based)")
    ap.add_argument("--out", default=None, help="keep the runs here (default: a temp dir)")
    args = ap.parse_args()
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="tc_case4_"))
    base = {"model": args.model, "engine": "python", "fields": False, "plots": False,
            "checkpoint": False, "error_estimate": False, "outputs": ["series"]}  # fmt: skip
    print(f"case4, model = {args.model!r}, Python engine; runs in {root}\n")
    print("| option | regime | period | zdot max | zdot min | p max | p min | p mean "
          "| energy residual | h iterations / step |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for k, (name, kw) in enumerate(OPTIONS):
        if args.only is not None and k not in args.only:
            continue
        if "wall_right" in kw and args.model == "lumped":
            continue  # walls that differ: θ uniform leaves out θ(+1) − θ(−1) (docs §11)
        scene = Scene.from_toml("case4", overrides=list({**base, **kw}.items()))
        out = root / f"opt{k}"
        run_scene(MPI.COMM_WORLD, scene, out, progress=False)
        s = json.loads((out / "summary.json").read_text())
        d = s["diagnostics"]
        a = d["amplitudes"]
        w = s["energy_balance"].get("walls") or {}
        st = s["stepping"]
        its = st.get("exchange_iterations", 0) / st["steps"]
        res = w.get("total_residual", s["energy_balance"]["max_relative_residual"])
        per = f"{d['period']:.4f}" if d["period"] else "—"
        print(f"| {name} | {d['regime']} | {per} | {a['zdot_max']:.3f} | {a['zdot_min']:.3f} "
              f"| {a['p_max']:.4f} | {a['p_min']:.4f} | "
              f"{d['p_mean']:.4f} | {res:.1e} | {its:.2f} |", flush=True)


if __name__ == "__main__":
    main()
