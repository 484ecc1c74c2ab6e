"""Field output of the FE model: XDMF for ParaView.

XDMF holds P1 and cell (DG0) data only, so P2 fields are interpolated onto P1 at the
vertices, and σ_xx = u_x − θ is written per cell. Open ``fields.xdmf`` in ParaView
with the "Xdmf3ReaderT" reader (the legacy XDMF reader crashes on dolfinx files).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # DOLFINx is imported where a writer needs it: the 1-D writer on
    from dolfinx import fem  # cached operators (field maps) runs without it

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
        from fe_frog.fem._dolfinx import io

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

    # ------------------------------------------------- the plate writers' shared steps
    def _plate_functions(self, stresses) -> fem.FunctionSpace:
        """Set ``self.f`` for a plate writer and return the cell space (DG0).

        θ, T_K, u, U_m (P1, u a vector of the plate's dimension), then per cell each of
        ``stresses`` and σ_xx in Pa, in that order (the XDMF order).
        """
        from fe_frog.fem._dolfinx import fem

        msh = self.problem.msh
        V1 = fem.functionspace(msh, ("Lagrange", 1))
        W1 = fem.functionspace(msh, ("Lagrange", 1, (msh.topology.dim,)))
        D0 = fem.functionspace(msh, ("DG", 0))
        self.f = {name: fem.Function(V, name=name)
                  for name, V in (("theta", V1), ("T_K", V1), ("u", W1), ("U_m", W1))}  # fmt: skip
        for comp in (*stresses, "sigma_xx_Pa"):
            self.f[comp] = fem.Function(D0, name=comp)
        return D0

    def _open_profiles(self, header: list[str], append: bool) -> None:
        """``profiles.csv`` beside the XDMF file (rank 0; closed in the writer's close)."""
        from fe_frog.output.series import CsvWriter

        self._csv = self._table = None
        self._profiles: list[tuple[float, dict]] = []  #: (tau, wall profile), rank 0
        if self.problem.msh.comm.rank == 0:
            csv = self.path.with_name("profiles.csv")
            fresh = not append or not csv.is_file()
            self._csv = open(csv, "w" if fresh else "a", newline="")  # closed by the writer
            self._table = CsvWriter(self._csv, header if fresh else None)

    def _write_plate(self, tau: float) -> dict:
        """Write the plate's fields at τ and its ``profiles.csv`` rows (collective).

        The fields are θ, u, the stress expressions ``self._expr`` and the SI copies; a
        row per wall node holds tau, wall, the backend's ``wall_coords``, P, gap and θ.
        Returns the wall profile.
        """
        fields = self.problem.update_fields()
        f = self.f
        f["theta"].interpolate(fields["theta"])
        f["u"].interpolate(fields["u"])
        for name, expr in self._expr.items():
            f[name].interpolate(expr)
        f["T_K"].x.array[:] = self._T0 * f["theta"].x.array
        f["U_m"].x.array[:] = self._U_scale * f["u"].x.array
        f["sigma_xx_Pa"].x.array[:] = self._P * f["s_xx"].x.array
        self.write_all(tau)
        prof = self.problem.wall_profile()
        if self._table is not None:
            keys = (*self.problem.fe.wall_coords, "P", "gap", "theta")
            for wall in ("left", "right"):
                w = prof[wall]
                for row in zip(*(w[k] for k in keys), strict=True):
                    self._table.writerow((float(tau), wall, *map(float, row)))
            self._csv.flush()
            self._profiles.append((tau, prof))
        return prof

    def _close_profiles(self) -> list[tuple[float, dict]]:
        """Close ``profiles.csv``; the profiles to draw (empty: none, or plots = false)."""
        if self._csv is None:
            return []
        self._csv.close()
        self._csv = None
        return self._profiles if self.problem.scene["plots"] else []

    def close(self) -> None:
        """Close the file."""
        if self._xdmf is not None:
            self._xdmf.close()
            self._xdmf = None


class FieldWriter:
    """θ, T, u, U, σ_xx (non-dimensional and SI) of the 1-D FE model as one XDMF series.

    The file has the layout of DOLFINx's ``XDMFFile`` (a PolyLine mesh, one temporal
    collection per field, HDF5 datasets ``/Function/<name>/<time>``), so ParaView's
    Xdmf3ReaderT and :func:`fe_frog.output.series.load_run` read it the same way. It is written
    with h5py by rank 0, from values gathered there (a 1-D mesh is small), or, for the
    compiled FE model, from its field maps (``field_values``: DOLFINx's interpolations as
    linear maps of Θ, taken once; no DOLFINx in the run then). DOLFINx
    rewrites its XML document and reopens the HDF5 file for every Function it writes,
    which cost five times the whole time step loop of a planned run. Nodes are stored
    sorted by x. The datasets are written at every output time; the XML document (which
    lists them all, so rewriting it per output costs O(outputs²)) is rewritten at most
    every :attr:`XML_EVERY_S` seconds of wall time and when the writer closes. A run that
    ends or is interrupted (SIGINT) therefore leaves a complete file; a process killed
    outright leaves one whose XML lacks at most the last XML_EVERY_S seconds of output
    times (their data are in the ``.h5``).

    Args:
        problem: the FE problem (its ``update_fields`` gives θ and u).
        path: the ``.xdmf`` file.
        append: continue an existing file (restart into the same directory).
    """

    NODE = ("theta", "T_K", "u", "U_m")
    CELL = ("sigma_xx", "sigma_xx_Pa")
    #: the longest wall time [s] between two rewrites of the XML document
    XML_EVERY_S = 0.5
    #: θ values kept in memory at most for :meth:`theta_history` (rank 0)
    KEEP_MAX = 2_000_000

    def __init__(self, problem, path: Path, *, append: bool = False) -> None:
        import numpy as np

        self.problem = problem
        self.path = Path(path)
        self.h5_path = self.path.with_suffix(".h5")
        p = problem.scene.params
        #: SI scales: displacement U* = L α T0 (1 + ν)/(1 − ν), temperature T0, stress P*
        self._U_scale = p.L * p.alpha1 * p.T0 * (1.0 + p.nu1) / (1.0 - p.nu1)
        self._T0, self._P = p.T0, p.P_star
        self.comm = problem.comm
        # the field maps of the compiled FE model (sorted arrays on every rank), else
        # DOLFINx's Functions, interpolated and gathered on rank 0
        maps = getattr(problem, "field_values", None)
        self._maps = maps is not None and maps() is not None
        if self._maps:
            xv, xc = problem.field_points()
        else:
            xv, xc = self._functions(problem)
        self._times: list[float] = []
        self._grids: dict = {}
        self._h5 = None
        #: the groups /Function/<name> and the (name, time key) datasets in the file: a
        #: lookup in the file per dataset cost as much as writing it
        self._groups: dict = {}
        self._written: set[tuple[str, str]] = set()
        self._xml_at = -math.inf  # when the XML was last written (time.monotonic)
        self._xml_stale = False
        #: (τ, θ at the nodes) of every output time, while the file is this run's alone
        self._kept: list | None = None if append else []
        if self.comm.rank != 0:
            return
        self._node_order, self._cell_order = np.argsort(xv), np.argsort(xc)
        if self._maps:  # already sorted
            self._node_order, self._cell_order = np.arange(xv.size), np.arange(xc.size)
        n = xv.size
        import h5py

        if append and self.h5_path.is_file():
            from fe_frog.output.series import xdmf_times

            self._h5 = h5py.File(self.h5_path, "a")
            xf = self._h5["Mesh/mesh/geometry"][:, 0]  # keep the file's node order
            self._node_order = self._node_order[np.argsort(np.argsort(xf))]
            self._n, self._nc = n, xc.size
            self._times = xdmf_times(self.path)
            return
        self._h5 = h5py.File(self.h5_path, "w")
        geo = np.zeros((n, 2))
        geo[:, 0] = xv[self._node_order]
        self._xv_file = geo[:, 0].copy()  # the nodes' x as the file holds them (sorted)
        self._h5.create_dataset("Mesh/mesh/geometry", data=geo)
        cells = np.column_stack([np.arange(n - 1), np.arange(1, n)])
        self._h5.create_dataset("Mesh/mesh/topology", data=cells)
        self._n, self._nc = n, xc.size
        self._write_xml()

    def _functions(self, problem):
        """The DOLFINx Functions the fields are interpolated into, and their x (rank 0)."""
        from fe_frog.fem._dolfinx import fem

        msh = problem.msh
        V1 = fem.functionspace(msh, ("Lagrange", 1))
        W0 = fem.functionspace(msh, ("DG", 0))
        self.f = {"theta": fem.Function(V1, name="theta"), "u": fem.Function(V1, name="u"),
                  "sigma_xx": fem.Function(W0, name="sigma_xx")}  # fmt: skip
        theta, u = problem.theta, problem.update_fields()["u"]
        self._sigma_expr = fem.Expression(u.dx(0) - theta, W0.element.interpolation_points)
        # where each rank's owned values go in the file: nodes and cells sorted by x
        xv = self._gather(V1.tabulate_dof_coordinates()[: self._owned(V1), 0])
        xc = self._gather(W0.tabulate_dof_coordinates()[: self._owned(W0), 0])
        return xv, xc

    def _values(self) -> dict | None:
        """θ, u, σ_xx now, in the file's order, on rank 0 (None elsewhere; collective)."""
        if self._maps:
            vals = self.problem.field_values()
        else:
            fields = self.problem.update_fields()
            f = self.f
            f["theta"].interpolate(fields["theta"])
            f["u"].interpolate(fields["u"])
            f["sigma_xx"].interpolate(self._sigma_expr)
            vals = {k: self._gather(fn.x.array[: self._owned(fn.function_space)])
                    for k, fn in f.items()}  # fmt: skip
        if self.comm.rank != 0:
            return None
        node, cell = self._node_order, self._cell_order
        return {"theta": vals["theta"][node], "u": vals["u"][node],
                "sigma_xx": vals["sigma_xx"][cell]}  # fmt: skip

    @staticmethod
    def _owned(V) -> int:
        return V.dofmap.index_map.size_local * V.dofmap.index_map_bs

    def _gather(self, a):
        """The owned arrays of every rank, concatenated on rank 0 (collective)."""
        import numpy as np

        parts = self.comm.gather(np.ascontiguousarray(a, dtype=float), root=0)
        return np.concatenate(parts) if self.comm.rank == 0 else None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def write(self, tau: float) -> None:
        """Write all fields at time τ (collective)."""
        out = self._values()
        if out is None:
            return
        out["T_K"] = self._T0 * out["theta"]
        out["U_m"] = self._U_scale * out["u"]
        out["sigma_xx_Pa"] = self._P * out["sigma_xx"]
        key = _time_name(tau)
        new = not self._times or tau > self._times[-1]
        if self._kept is not None:
            if new and (len(self._kept) + 1) * self._n <= self.KEEP_MAX:
                self._kept.append((float(tau), out["theta"]))
            else:  # a time written again, or too many: the figure reads the file
                self._kept = None
        for name in (*self.NODE, *self.CELL):
            group = self._group(name)
            if (name, key) in self._written:  # a restart writing its start time again (or
                del group[key]  # a time the XML of a killed run had not listed yet)
            _dataset(group, key, out[name].reshape(-1, 1))
            self._written.add((name, key))
        if new:
            self._times.append(tau)
        self._xml_stale = True
        if time.monotonic() - self._xml_at >= self.XML_EVERY_S:
            self._h5.flush()
            self._write_xml()

    def theta_history(self):
        """θ(x, τ) of the file, from memory (rank 0), or None.

        (times, x, θ[time, node]) as :meth:`fe_frog.output.series.Run.fields` reads it
        back. None: the file holds other runs' times too (a restart appended to it), or
        more than :data:`KEEP_MAX` values.
        """
        import numpy as np

        if not self._kept or self.comm.rank != 0:
            return None
        times = np.array([t for t, _ in self._kept])
        return times, self._xv_file.copy(), np.array([th for _, th in self._kept])

    def _group(self, name: str):
        """The HDF5 group ``/Function/<name>`` (opened or made once, then kept)."""
        group = self._groups.get(name)
        if group is None:
            group = self._groups[name] = self._h5.require_group(f"Function/{name}")
            self._written.update((name, key) for key in group)
        return group

    def _grid(self, name: str, t: float) -> str:
        """The XML of one field at one time (cached: the document is rewritten per output)."""
        item = self._grids.get((name, t))
        if item is None:
            center, size = ("Node", self._n) if name in self.NODE else ("Cell", self._nc)
            inc = ("<xi:include xpointer=\"xpointer(/Xdmf/Domain/Grid[@GridType='Uniform'][1]"
                   "/*[self::Topology or self::Geometry])\" />")  # fmt: skip
            item = "\n".join([
                f'      <Grid Name="{name}" GridType="Uniform">', f"        {inc}",
                f'        <Time Value="{t:.17g}" />',
                f'        <Attribute Name="{name}" AttributeType="Scalar" Center="{center}">',
                f'          <DataItem Dimensions="{size} 1" Format="HDF">'
                f"{self.h5_path.name}:/Function/{name}/{_time_name(t)}</DataItem>",
                "        </Attribute>", "      </Grid>",
            ])  # fmt: skip
            self._grids[(name, t)] = item
        return item

    def _write_xml(self) -> None:
        """The whole XML document for the times written so far (atomically replaced)."""
        from fe_frog.output.series import atomic_write

        h5 = self.h5_path.name
        n = self._n
        lines = [
            '<?xml version="1.0"?>', '<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>',
            '<Xdmf Version="3.0" xmlns:xi="https://www.w3.org/2001/XInclude">', "  <Domain>",
            '    <Grid Name="mesh" GridType="Uniform">',
            f'      <Topology TopologyType="PolyLine" NumberOfElements="{n - 1}" '
            'NodesPerElement="2">',
            f'        <DataItem Dimensions="{n - 1} 2" NumberType="Int" Format="HDF">'
            f"{h5}:/Mesh/mesh/topology</DataItem>",
            "      </Topology>", '      <Geometry GeometryType="XY">',
            f'        <DataItem Dimensions="{n} 2" Format="HDF">{h5}:/Mesh/mesh/geometry'
            "</DataItem>",
            "      </Geometry>", "    </Grid>",
        ]  # fmt: skip
        for name in (*self.NODE, *self.CELL):
            lines.append(f'    <Grid Name="{name}" GridType="Collection" '
                         'CollectionType="Temporal">')  # fmt: skip
            lines += [self._grid(name, t) for t in self._times]
            lines.append("    </Grid>")
        lines += ["  </Domain>", "</Xdmf>", ""]
        atomic_write(self.path, "\n".join(lines).encode(), durable=False)
        self._xml_at = time.monotonic()
        self._xml_stale = False

    def close(self) -> None:
        """Write what is pending and close the HDF5 file (idempotent)."""
        if self._h5 is not None:
            self._h5.flush()
            if self._xml_stale:
                self._write_xml()
            self._h5.close()
            self._h5, self._groups = None, {}


def _dataset(group, name: str, data) -> None:
    """A contiguous float64 dataset ``name`` of ``group`` holding ``data`` (h5py's low-level API).

    The same dataset as ``group.create_dataset(name, data=data)`` (type, shape, layout,
    creation properties) at a third of the cost: the high-level call's argument handling
    took two thirds of the field output of a planned run (726 datasets at 121 output times).
    """
    import h5py
    import numpy as np

    data = np.ascontiguousarray(data, dtype=np.float64)
    space = h5py.h5s.create_simple(data.shape)
    dset = h5py.h5d.create(group.id, name.encode(), h5py.h5t.IEEE_F64LE, space)
    dset.write(h5py.h5s.ALL, h5py.h5s.ALL, data)


def _time_name(t: float) -> str:
    """DOLFINx's dataset name of a time: the shortest repr, '.' replaced by '_'."""
    return repr(float(t)).rstrip("0").rstrip(".").replace(".", "_") if t != int(t) else str(int(t))
