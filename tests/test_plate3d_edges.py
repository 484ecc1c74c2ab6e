"""Edge and corner wall pressures of the 3-D plate under refinement (docs/plate3d.md §5).

The wall-heated θ = cosh(5x)/cosh(5), every face free, W/L = H/L = 2, on hexahedral
tensor boxes graded to the wall edges (fe_frog.models.plate3d.mesh.graded_nodes), solved
on the quarter y, z < 1 with rollers on the symmetry planes. Reference numbers come from
`python benchmarks/plate3d_edges.py --n 8 16 32 --layers 0 4 8 12` (bilateral), the run
docs/plate3d.md §5 quotes; the quarter is checked against the whole box here.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from fe_frog.models.plate3d.mesh import (
    FREE_BOTTOM,
    FREE_FRONT,
    graded_nodes,
    quarter_tags,
    tensor_box,
)
from fe_frog.models.plate3d.static import StaticBox

NU = 0.3
KAPPA = 1.0 - 2.0 * NU  # every face free


def _theta(x):
    return np.cosh(5.0 * x[0]) / np.cosh(5.0)


def _solve(comm, n, layers, *, full=False, contact="bilateral"):
    """The right wall's (y, z, P/κθ̄, gap) and p̄/κθ̄ of the box or its quarter."""
    xs = graded_nodes(-1.0, 1.0, n, layers)
    if full:
        ys = graded_nodes(0.0, 2.0, n, layers)
        msh, ft = tensor_box(comm, xs, ys, ys)
        sb = StaticBox(msh, ft, 2.0, 2.0, nu=NU, contact=contact)
    else:
        ys = graded_nodes(0.0, 1.0, n // 2, layers, ends="a")
        msh, ft = tensor_box(comm, xs, ys, ys)
        ft = quarter_tags(msh, ft)
        sb = StaticBox(msh, ft, 1.0, 1.0, nu=NU, sides="constrained", ends="constrained",
                       contact=contact)  # fmt: skip
    w = sb.solve(_theta)
    sb.destroy()
    r = w.wall < 0
    s = KAPPA * w.theta_bar
    return w.y[r], w.z[r], w.P[r] / s, w.gap[r], w.pbar / s


def _at(y, z, P, yy, zz):
    i = np.argmin((y - yy) ** 2 + (z - zz) ** 2)
    assert abs(y[i] - yy) + abs(z[i] - zz) < 1e-12
    return float(P[i])


def test_graded_nodes_are_nested_and_geometric():
    """n → 2n bisects every cell; the layers halve the end cell; zone refinement bisects."""
    a = graded_nodes(-1.0, 1.0, 8, 3, zone=0.5, refine=1)
    b = graded_nodes(-1.0, 1.0, 16, 3, zone=0.5, refine=1)
    assert np.all(np.min(np.abs(a[:, None] - b[None, :]), axis=1) < 1e-15)
    assert b.size - 1 == 2 * (a.size - 1) - 2 * 3  # every cell bisected; 3 layers per end
    h = np.diff(a)
    assert h[:4] == pytest.approx([0.125 / 8, 0.125 / 8, 0.125 / 4, 0.125 / 2], rel=1e-14)
    assert np.all(np.isclose(h[4:7], 0.125)) and np.isclose(h[7], 0.25)  # zone (−1, −0.5)
    assert np.allclose(a, -a[::-1], atol=1e-15)
    one = graded_nodes(0.0, 1.0, 4, 2, ends="a")
    assert one.tolist() == [0.0, 0.0625, 0.125, 0.25, 0.5, 0.75, 1.0]
    with pytest.raises(ValueError, match="layers"):
        graded_nodes(0.0, 1.0, 4, -1)


def test_tensor_box_puts_the_nodes_on_the_lines_and_tags_the_faces(comm):
    xs = graded_nodes(-1.0, 1.0, 4, 2)
    ys = graded_nodes(0.0, 1.5, 3, 1, ends="a")
    zs = np.array([0.0, 0.3, 1.0])
    msh, ft = tensor_box(comm, xs, ys, zs)
    g = msh.geometry.x
    for axis, v in enumerate((xs, ys, zs)):
        assert np.all(np.min(np.abs(g[:, axis, None] - v[None, :]), axis=1) < 1e-14)
    counts = {t: comm.allreduce(int(np.sum(ft.values == t))) for t in range(1, 7)}
    ny, nz, nx = ys.size - 1, zs.size - 1, xs.size - 1
    assert counts == {1: ny * nz, 2: ny * nz, 3: nx * ny, 4: nx * ny, 5: nx * nz, 6: nx * nz}
    q = quarter_tags(msh, ft)
    assert comm.allreduce(int(np.sum(q.values == FREE_FRONT))) == nx * nz
    assert comm.allreduce(int(np.sum(q.values == FREE_BOTTOM))) == nx * ny
    with pytest.raises(ValueError, match="increasing"):
        tensor_box(comm, xs[::-1], ys, zs)


@pytest.mark.parametrize("contact", ["bilateral", "unilateral"])
def test_quarter_box_is_the_whole_box(comm, contact):
    """θ(x) on a box symmetric in y and z: the quarter with rollers on y = 1, z = 1 has the
    whole box's wall pressures (every face free, the null space pinned) to round-off, and
    bilateral p̄ = (1 − 2ν) θ̄ on both (the identity of docs/plate3d.md §3)."""
    yq, zq, Pq, gq, pq = _solve(comm, 8, 2, contact=contact)
    yf, zf, Pf, gf, pf = _solve(comm, 8, 2, full=True, contact=contact)
    assert pq == pytest.approx(pf, rel=1e-10)
    if contact == "bilateral":
        assert pq == pytest.approx(1.0, rel=1e-11)
    else:
        assert pq > 1.0 and np.any(gq > 0.0)  # lift-off raises p̄ (§3)
    for y, z, P, g in zip(yq, zq, Pq, gq, strict=True):
        i = np.argmin((yf - y) ** 2 + (zf - z) ** 2)
        assert abs(yf[i] - y) + abs(zf[i] - z) < 1e-12
        assert P == pytest.approx(Pf[i], abs=1e-9 * np.max(np.abs(Pf)))
        assert g == pytest.approx(gf[i], abs=1e-9)


def test_bilateral_edge_pressure_is_bounded_under_geometric_layers(comm):
    """The bilateral mid-edge and corner tractions converge as the cells at the wall edges
    shrink (n = 8 fixed, 4, 6, 8 geometric layers: h_min = h/16, h/64, h/256): the
    increments fall by 0.37 per two layers (observed; rate 0.72, 0.71 in h_min). A logarithmic
    singularity would keep them constant (rate 0). Values: the benchmark's n = 8 rows."""
    mid, corner = [], []
    for k in (4, 6, 8):
        y, z, P, _, pbar = _solve(comm, 8, k)
        assert pbar == pytest.approx(1.0, rel=1e-10)
        mid.append(_at(y, z, P, 0.0, 1.0))
        corner.append(_at(y, z, P, 0.0, 0.0))
    assert mid[2] == pytest.approx(-3.853952206, rel=1e-8)  # benchmark, n = 8, layers = 8
    assert corner[2] == pytest.approx(-6.462867553, rel=1e-8)
    for v in (mid, corner):
        q = 0.5 * np.log2((v[1] - v[0]) / (v[2] - v[1]))  # per halving of h_min
        assert q > 0.5


@pytest.mark.serial
def test_the_benchmark_prints_and_writes_the_rates(tmp_path):
    """benchmarks/plate3d_edges.py on n = 4, 8, 16 (equal cells) and 2 layers: CSV, JSON
    with the rows, the observed rates and the layer increments; the centre rate is the
    one of test_plate3d_interior_pressure_converges (3.3), the p̄ identity holds."""
    out = tmp_path / "edges"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "plate3d_edges.py"), "--n", "4", "8", "16",
         "--layers", "0", "2", "--out", str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "observed rates" in proc.stdout and out.with_suffix(".csv").stat().st_size > 0
    doc = json.loads(out.with_suffix(".json").read_text())
    assert len(doc["rows"]) == 6 and all(r["ok"] for r in doc["rows"])
    (eq,) = [r for r in doc["rates"] if r["layers"] == 0]
    assert eq["P_centre"] == pytest.approx(3.31, abs=0.01)  # 1.8179, 1.7073, 1.6961 (§5)
    inc = [r for r in doc["layer_increments"] if r["n"] == 16]
    assert inc[0]["P_mid_edge"] < 0.0  # the layers deepen the edge tension (§5)
