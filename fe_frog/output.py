"""Field output (XDMF for ParaView) and checkpoints of the FE model.

XDMF holds P1 and cell (DG0) data only, so P2 fields are interpolated onto P1 at the
vertices, and σ_xx = u_x − θ is written per cell. Open ``fields.xdmf`` in ParaView
with the "Xdmf3ReaderT" reader (the legacy XDMF reader crashes on dolfinx files).

Checkpoints hold everything needed to continue a run bit-for-bit: θ at the current
and the previous time level (gathered with their dof coordinates, so a restart may
use another number of ranks), the scalars of both levels, the mode, the step sizes
and the counters. They are written on rank 0 to a temporary file and renamed.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from fe_frog._dolfinx import MPI, fem, io
from fe_frog.io import CHECKPOINT_VERSION

__all__ = ["FieldWriter", "load_checkpoint", "save_checkpoint"]

_SCALARS = ("z", "zd", "W", "Q", "p", "g", "F", "wall", "hF", "dG")


class FieldWriter:
    """θ, T, u, U, σ_xx (non-dimensional and SI) as time series in one XDMF file.

    Args:
        problem: the FE problem (its ``update_fields`` gives θ and u).
        path: the ``.xdmf`` file.
        append: continue an existing file (restart into the same directory).
    """

    def __init__(self, problem, path: Path, *, append: bool = False) -> None:
        self.problem = problem
        msh = problem.msh
        self.path = Path(path)
        p = problem.scene.params
        self._U_scale = p.L * p.alpha1 * p.T0 * (1.0 + p.nu1) / (1.0 - p.nu1)
        self._T0, self._P = p.T0, p.P_star
        V1 = fem.functionspace(msh, ("Lagrange", 1))
        W0 = fem.functionspace(msh, ("DG", 0))
        self.f = {
            "theta": fem.Function(V1, name="theta"),
            "T_K": fem.Function(V1, name="T_K"),
            "u": fem.Function(V1, name="u"),
            "U_m": fem.Function(V1, name="U_m"),
            "sigma_xx": fem.Function(W0, name="sigma_xx"),
            "sigma_xx_Pa": fem.Function(W0, name="sigma_xx_Pa"),
        }
        theta, u = problem.theta, problem.update_fields()["u"]
        self._sigma_expr = fem.Expression(
            u.dx(0) - theta, W0.element.interpolation_points
        )
        self._xdmf = io.XDMFFile(msh.comm, str(self.path), "a" if append else "w")
        if not append:
            self._xdmf.write_mesh(msh)

    def __enter__(self) -> FieldWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def write(self, tau: float) -> None:
        """Write all fields at time τ (collective)."""
        fields = self.problem.update_fields()
        f = self.f
        f["theta"].interpolate(fields["theta"])
        f["u"].interpolate(fields["u"])
        f["sigma_xx"].interpolate(self._sigma_expr)
        for si, nd, s in (
            ("T_K", "theta", self._T0),
            ("U_m", "u", self._U_scale),
            ("sigma_xx_Pa", "sigma_xx", self._P),
        ):
            f[si].x.array[:] = s * f[nd].x.array
        for fn in f.values():
            self._xdmf.write_function(fn, tau)
        self.flush()

    def flush(self) -> None:
        """Flush the HDF5 heavy data and the XML, so the file is complete at every output."""
        self._xdmf.flush()

    def close(self) -> None:
        """Close the file."""
        if self._xdmf is not None:
            self._xdmf.close()
            self._xdmf = None


def _gather(comm: MPI.Comm, V: fem.FunctionSpace, vec) -> tuple[np.ndarray, np.ndarray] | None:
    n = V.dofmap.index_map.size_local
    x = V.tabulate_dof_coordinates()[:n, 0].copy()
    vals = vec.array_r[:n].copy()
    xs = comm.gather(x, root=0)
    vs = comm.gather(vals, root=0)
    if comm.rank != 0:
        return None
    x, v = np.concatenate(xs), np.concatenate(vs)
    order = np.argsort(x, kind="stable")
    return x[order], v[order]


def _scatter(V: fem.FunctionSpace, x_ck: np.ndarray, v_ck: np.ndarray, vec) -> bool:
    """Put checkpoint values into the owned dofs; True when the dofs matched exactly."""
    n = V.dofmap.index_map.size_local
    x = V.tabulate_dof_coordinates()[:n, 0]
    idx = np.searchsorted(x_ck, x)
    idx = np.clip(idx, 0, x_ck.size - 1)
    left = np.clip(idx - 1, 0, x_ck.size - 1)
    near = np.where(np.abs(x_ck[left] - x) < np.abs(x_ck[idx] - x), left, idx)
    exact = bool(x_ck.size and np.all(np.abs(x_ck[near] - x) <= 1e-12))
    arr = vec.getArray()
    arr[:] = v_ck[near] if exact else np.interp(x, x_ck, v_ck)
    return exact


def save_checkpoint(problem, path: Path, *, series_rows: int, extra: dict | None = None) -> None:
    """Write a checkpoint of ``problem`` (collective; rank 0 writes)."""
    comm = problem.comm
    now = _gather(comm, problem.V, problem.now.theta)
    prev = _gather(comm, problem.V, problem.prev.theta)
    if comm.rank != 0:
        return
    meta = {
        "version": CHECKPOINT_VERSION,
        "model": problem.model_name,
        "tau": problem.tau,
        "mode": problem.mode,
        "dt_prev": problem.dt_prev,
        "dt_next": problem.dt_next,
        "E0": problem.E0,
        "counters": asdict(problem.counters),
        "now": {k: getattr(problem.now, k) for k in _SCALARS},
        "prev": {k: getattr(problem.prev, k) for k in _SCALARS},
        "series_rows": series_rows,
        "discretization": {
            k: problem.scene[k] for k in ("cells", "degree", "mass", "scheme", "adaptive")
        },
        "scene_toml": problem.scene.to_toml(),
        **(extra or {}),
    }
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(
        tmp,
        meta=np.array(json.dumps(meta)),
        x=now[0],
        theta=now[1],
        theta_prev=prev[1],
    )
    os.replace(tmp, path)


def read_checkpoint(path: Path) -> dict:
    """The checkpoint's metadata and arrays (any rank)."""
    with np.load(Path(path)) as d:
        meta = json.loads(str(d["meta"]))
        meta["_x"], meta["_theta"], meta["_theta_prev"] = d["x"], d["theta"], d["theta_prev"]
    return meta


def load_checkpoint(problem, path: Path) -> dict:
    """Restore ``problem`` from a checkpoint; returns its metadata (collective)."""
    from fe_frog.parameters import ParameterError
    from fe_frog.problem import Counters

    comm = problem.comm
    meta = None
    err = None
    if comm.rank == 0:
        try:
            meta = read_checkpoint(path)
        except (OSError, ValueError, KeyError) as exc:
            err = f"cannot read checkpoint {path}: {exc}"
    err = comm.bcast(err, root=0)
    if err:
        raise ParameterError(err)
    meta = comm.bcast(meta, root=0)
    if meta.get("version") != CHECKPOINT_VERSION or meta.get("model") != problem.model_name:
        raise ParameterError(
            f"checkpoint {path} is version {meta.get('version')} of model {meta.get('model')}; "
            f"this run needs version {CHECKPOINT_VERSION} of model {problem.model_name}"
        )
    exact = _scatter(problem.V, meta["_x"], meta["_theta"], problem.now.theta)
    _scatter(problem.V, meta["_x"], meta["_theta_prev"], problem.prev.theta)
    exact = comm.allreduce(exact, op=MPI.LAND)
    for snap, key in ((problem.now, "now"), (problem.prev, "prev")):
        for k in _SCALARS:
            setattr(snap, k, meta[key][k])
    problem.tau = meta["tau"]
    problem.mode = meta["mode"]
    problem.dt_prev = meta["dt_prev"]
    problem.dt_next = meta["dt_next"]
    problem.E0 = meta["E0"]
    problem.counters = Counters(**meta["counters"])
    meta["exact_dofs"] = exact
    return meta
