"""Field output of the FE model: XDMF for ParaView.

XDMF holds P1 and cell (DG0) data only, so P2 fields are interpolated onto P1 at the
vertices, and σ_xx = u_x − θ is written per cell. Open ``fields.xdmf`` in ParaView
with the "Xdmf3ReaderT" reader (the legacy XDMF reader crashes on dolfinx files).
"""

from __future__ import annotations

from pathlib import Path

from fe_frog._dolfinx import fem, io

__all__ = ["FieldWriter", "XdmfSeries"]


class XdmfSeries:
    """The part every field writer shares: one XDMF file of Functions over time.

    Opens ``path`` (writing the mesh unless it ``append``s to an existing file), writes a
    set of Functions at a time with :meth:`write_all` and flushes, so the file is complete
    at every output time; closes as a context manager. Subclasses fill ``self.f``.

    Args:
        problem: the FE model (``msh``, ``scene``).
        path: the ``.xdmf`` file.
        append: continue an existing file (restart into the same directory).
    """

    def __init__(self, problem, path: Path, *, append: bool = False) -> None:
        self.problem = problem
        self.path = Path(path)
        p = problem.scene.params
        #: SI scales: displacement U* = L α T0 (1 + ν)/(1 − ν), temperature T0, stress P*
        self._U_scale = p.L * p.alpha1 * p.T0 * (1.0 + p.nu1) / (1.0 - p.nu1)
        self._T0, self._P = p.T0, p.P_star
        self.f: dict[str, fem.Function] = {}
        msh = problem.msh
        self._xdmf = io.XDMFFile(msh.comm, str(self.path), "a" if append else "w")
        if not append:
            self._xdmf.write_mesh(msh)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def write_all(self, tau: float) -> None:
        """Write every Function of ``self.f`` at time τ and flush (collective)."""
        for fn in self.f.values():
            self._xdmf.write_function(fn, tau)
        self._xdmf.flush()

    def close(self) -> None:
        """Close the file."""
        if self._xdmf is not None:
            self._xdmf.close()
            self._xdmf = None


class FieldWriter(XdmfSeries):
    """θ, T, u, U, σ_xx (non-dimensional and SI) as time series in one XDMF file.

    Args:
        problem: the FE problem (its ``update_fields`` gives θ and u).
        path: the ``.xdmf`` file.
        append: continue an existing file (restart into the same directory).
    """

    def __init__(self, problem, path: Path, *, append: bool = False) -> None:
        super().__init__(problem, path, append=append)
        msh = problem.msh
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
        self.write_all(tau)
