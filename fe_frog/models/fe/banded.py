"""The 1-D FE model on the compiled loop: DOLFINx's assembled operators in band form.

In 1-D the heat operators of :mod:`fe_frog.fem.heat` are banded once the dofs are sorted
along x (half bandwidth 1 for P1, 2 for P2). :mod:`fe_frog.models.fe.extract` takes them,
once, from DOLFINx's PETSc matrices and vectors into
:class:`~fe_frog.models.fe.operators.BandedOperators` (M, Kt = K + Bi B in band form, ∫φ_i,
b, b_R, θ0, the pressure weights s with p = s·Θ, the field maps), and
:mod:`fe_frog.models.fe.operators` caches them on disk: a run whose operators are cached
imports no DOLFINx. The discretization is DOLFINx's, entry for entry; only the
factorization of (M + c Kt) is another one (a band LU, ``loop_banded.c``), so the results
are the PETSc engine's to round-off.

The vectors of this backend are NumPy arrays of the whole system, in the sorted order,
on every rank: the redundant small-system path. Every rank holds the operators and runs
the same loop on the same data, with no collective per step; the values every
"collective" method returns are the same on every rank by construction.

:class:`CompiledFrogSlider1D` is :class:`~fe_frog.models.compiled.CompiledCoupler` on this
backend: ``fe_frog_run_banded`` runs the steps between output milestones; at a milestone
the fields come from the field maps (:meth:`CompiledFrogSlider1D.field_values`), or for a
system too large for them through DOLFINx (:meth:`CompiledFrogSlider1D.update_fields`).
Checkpoints hold (x, θ) as the PETSc engine's do, so either engine restarts from the
other's.
"""

from __future__ import annotations

import numpy as np

from fe_frog.cloop import build as cloop
from fe_frog.cloop import layout as loop_layout
from fe_frog.config.capabilities import check_supported
from fe_frog.core.parameters import ParameterError
from fe_frog.engine.coupler import Thermal
from fe_frog.models.compiled import CompiledCoupler

__all__ = ["SETUP_KEYS", "BandedFEThermal", "CompiledFrogSlider1D", "Setups",
           "too_large_to_replicate"]  # fmt: skip

_BH = loop_layout.index(loop_layout.BAND_HEAD)
_BS = loop_layout.index(loop_layout.BAND_SLOT)
#: factorizations the compiled loop keeps at most (one per distinct c: a fixed-step run has
#: the step's and BDF2's start, an adaptive one a level of the controller's ladder each),
#: the last one the scratch slot of one-off steps (event location, a step shortened to a
#: milestone), as linalg.OperatorCache keeps them
SLOTS = 32
#: doubles of the factorization cache at most (fewer slots for large n, at least 4)
SLOT_BUDGET = 1 << 22
#: doubles of the row buffer of one kernel call at most (its rows shrink as n grows)
ROW_BUDGET = 1 << 22
#: the scene keys the FE set-up reads (:class:`FEThermal`, :class:`BandedFEThermal`: mesh,
#: space, θ0, the operators, the gap operator), besides Bi and whether fields are written
SETUP_KEYS = ("cells", "degree", "mass", "pressure", "theta0", "contact", "Bi_gap")


def too_large_to_replicate(comm, values: dict) -> str | None:
    """Why ``engine = "auto"`` keeps a parallel FE run distributed (None: it replicates).

    Every rank holds the whole system on this path, which pays while the system is small:
    from :data:`fe_frog.core.operators.REDUNDANT_BELOW` dofs on, as for the redundant LU, a run on
    several ranks stays on the distributed PETSc loop (``engine = "compiled"`` replicates
    it anyway).
    """
    from fe_frog.core.operators import REDUNDANT_BELOW

    dofs = values["cells"] * values["degree"] + 1
    if comm.size == 1 or values["engine"] == "compiled" or dofs < REDUNDANT_BELOW:
        return None
    return (
        f"{dofs} dofs on {comm.size} ranks (the compiled FE loop holds the whole system on "
        f"every rank; below {REDUNDANT_BELOW} dofs it does)"
    )


class BandedFEThermal(Thermal):
    """The FE heat/pressure backend on the banded operators DOLFINx assembled.

    Args:
        comm: communicator (every rank holds the whole system).
        scene: the scene.
        ops: the operators (:class:`~fe_frog.models.fe.operators.BandedOperators`).
        lib: ``(ffi, lib)`` of the compiled loop (its band factorization and stage).
        built: ``(fe, extraction)``, the DOLFINx backend that assembled ``ops`` and its
            :class:`~fe_frog.models.fe.extract.Extraction` (None: ``ops`` came from the
            cache, and the run needs no DOLFINx; the large systems' fields need it).

    :meth:`build` makes one, through the operator cache.
    """

    model_name = "fe"

    def __init__(self, comm, scene, ops, lib, built=None) -> None:
        self.comm, self.scene, self.ops = comm, scene, ops
        self.fe, self._ex = (None, None) if built is None else built
        self._pvec = None  # a PETSc vector of V (built backends: update_fields), on demand
        self._ffi, self._lib = lib
        self.n, self.kb, self.lumped, self.x = ops.n, ops.kb, ops.lumped, ops.x
        self.Kb, self.Mb, self.vec = ops.Kb, ops.Mb, ops.vec
        n = self.n
        self.mv, self.bv, self.sv = self.vec[:n], self.vec[n : 2 * n], self.vec[2 * n :]
        self._slot_len = len(loop_layout.BAND_SLOT) + n * (2 * self.kb + 2)
        #: the compiled loop's factorizations (it keeps them across calls)
        self.slots = max(4, min(SLOTS, SLOT_BUDGET // self._slot_len))
        self.cache = np.zeros(len(loop_layout.BAND_HEAD) + self.slots * self._slot_len)
        self._Kb_gap = ops.Kb_gap
        #: the compiled loop's factorizations of the open contact's K + Bi_gap B (as many
        #: slots; only the head when there is no gap operator)
        self.cache_gap = np.zeros(len(loop_layout.BAND_HEAD))
        self._p_Kb_gap = self._ffi.NULL
        if self._Kb_gap is not None:
            self._p_Kb_gap = self._ffi.from_buffer("double[]", self._Kb_gap)
            self.cache_gap = np.zeros(self.cache.size)
        self.fresh()
        fb = self._ffi.from_buffer
        self._p_Kb = fb("double[]", self.Kb)
        self._p_Mb = self._ffi.NULL if self.Mb is None else fb("double[]", self.Mb)
        self._p_vec = fb("double[]", self.vec)
        self._bR = None  # the right face's wall vector (walls that differ), on demand

    @classmethod
    def build(cls, comm, scene, fields: bool, lib) -> BandedFEThermal:
        """The backend of ``scene``, its operators from the cache or assembled (collective)."""
        from fe_frog.models.fe import operators

        def assemble():
            from fe_frog.models.fe.extract import assemble

            ops, fe, ex = assemble(comm, scene, fields)
            return ops, (fe, ex)

        v = scene.values
        ops, built = operators.cached(comm, Setups.key(scene, fields),
                                      v["cells"] * v["degree"] + 1, assemble)  # fmt: skip
        return cls(comm, scene, ops, lib, built)

    def fresh(self) -> None:
        """Forget every factorization (the loop's and Python's): as just built."""
        from fe_frog.core.operators import OperatorCache

        self.cache[:] = 0.0
        self.cache_gap[:] = 0.0
        self._units = OperatorCache(self._build_slot, lambda _s: None)
        if self._Kb_gap is not None:
            self._units_gap = OperatorCache(lambda c: self._build_slot(c, gap=True),
                                            lambda _s: None)  # fmt: skip

    # ------------------------------------------------------------- vectors
    def vector(self) -> np.ndarray:  # noqa: D102
        return np.zeros(self.n)

    def set_initial(self, out: np.ndarray) -> None:  # noqa: D102
        out[:] = self.ops.theta0

    def combine(self, out, terms) -> None:  # noqa: D102
        a, x = terms[0]
        np.multiply(x, a, out=out)
        for a, x in terms[1:]:
            out += a * x

    def axpy(self, out, a, x) -> None:  # noqa: D102
        out += a * x

    # ------------------------------------------------------------- stages
    def _build_slot(self, c: float, *, gap: bool = False):
        slot = np.zeros(self._slot_len)
        p_slot = self._ffi.from_buffer("double[]", slot)
        Kb = self._p_Kb_gap if gap else self._p_Kb
        self._lib.fe_frog_band_unit(self.n, self.kb, int(self.lumped), Kb, self._p_Mb,
                                    self._p_vec, c, p_slot)  # fmt: skip
        unit = slot[self._slot_len - self.n :]
        return slot, (unit, float(slot[_BS["P_unit"]]), float(slot[_BS["wall_unit"]]))

    def stage_hom(self, c, r, q, out, *, keep, gap: bool = False) -> None:  # noqa: D102
        slot = (self._units_gap if gap else self._units)(c, keep=keep)[0]
        fb = self._ffi.from_buffer
        r = np.ascontiguousarray(r, dtype=float)
        self._lib.fe_frog_band_stage(self.n, self.kb, int(self.lumped), self._p_Mb, self._p_vec,
                                     fb("double[]", slot), c, fb("double[]", r), q,
                                     fb("double[]", out))  # fmt: skip

    def unit(self, c, *, keep):  # noqa: D102
        return self._units(c, keep=keep)[1]

    #: the two faces apart (walls that differ, ``wall_right``): :meth:`right_vector`
    faces = True

    def right_vector(self) -> np.ndarray:
        """b_R, the wall vector of the face x = +1 alone, sorted (collective on first use)."""
        if self._bR is None:
            self._bR = self.ops.bR
            #: [∫φ_i | b_R | s]: the stage of a unit flux at x = +1 (unit_right)
            self._vecR = np.ascontiguousarray(np.concatenate([self.mv, self._bR, self.sv]))
            self._p_vecR = self._ffi.from_buffer("double[]", self._vecR)
        return self._bR

    def unit_right(self, c, *, keep):
        """(Θ_R, p(Θ_R), Θ_R(+1)): (M + c Kt) Θ_R = c b_R on the slot's factors."""
        bR = self.right_vector()
        slot = self._units(c, keep=keep)[0]
        fb = self._ffi.from_buffer
        out, r = np.zeros(self.n), np.zeros(self.n)
        self._lib.fe_frog_band_stage(self.n, self.kb, int(self.lumped), self._p_Mb, self._p_vecR,
                                     fb("double[]", slot), c, fb("double[]", r), 1.0,
                                     fb("double[]", out))  # fmt: skip
        return out, float(self.sv @ out), float(bR @ out)

    def wall_right(self, theta) -> float:
        """θ(+1) = b_R · θ (θ(−1) = :meth:`wall_sum` − this)."""
        return float(self.right_vector() @ theta)

    def stage_hom_open(self, c, r, q, out, *, keep) -> None:
        """The open-contact stage on K + Bi_gap B (FEThermal.stage_hom_open; Python path)."""
        self.stage_hom(c, r, q, out, keep=keep, gap=True)

    def pressure(self, theta) -> float:  # noqa: D102
        return float(self.sv @ theta)

    def wall_sum(self, theta) -> float:  # noqa: D102
        return float(self.bv @ theta)

    def integral(self, theta) -> float:  # noqa: D102
        return float(self.mv @ theta)

    def error_norm(self, e, c, now, new, rtol, atol, *, keep) -> float:
        """FEThermal.error_norm: (M + c Kt)⁻¹ M e relative to rtol max(|now|, |new|) + atol."""
        ef = np.empty(self.n)
        self.stage_hom(c, e, 0.0, ef, keep=keep)
        sc = np.maximum(np.abs(now), np.abs(new)) * rtol + atol
        return float(np.max(np.abs(ef / sc)))

    # ------------------------------------------------------------- fields, checkpoints
    @property
    def _own(self) -> np.ndarray:
        """The sorted positions of this rank's owned PETSc dofs (built backends only)."""
        return self._ex.own

    def petsc_theta(self, theta: np.ndarray):
        """θ as a PETSc vector of V (this rank's owned dofs; no communication; built only)."""
        if self._pvec is None:
            self._pvec = self.fe.vector()
        self._pvec.array[: self._ex.own.size] = theta[self._ex.own]
        return self._pvec

    def update_fields(self, theta: np.ndarray, *, free: bool = False) -> dict:
        """θ and u as DOLFINx Functions (collective; backends built, not cached, only)."""
        if self.fe is None:
            raise RuntimeError("operators from the cache: no DOLFINx Functions "
                               "(field_values gives the fields)")  # fmt: skip
        return self.fe.update_fields(self.petsc_theta(theta), free=free)

    def field_values(self, theta: np.ndarray, *, free: bool = False) -> dict | None:
        """The field writer's θ, u (vertices) and σ_xx (cells), sorted by x, or None.

        From the field maps (:mod:`~fe_frog.models.fe.operators`): the same on every rank,
        no communication, no DOLFINx. None for a system too large for maps.
        """
        m = self.ops.maps
        if not m:
            return None
        tag = "_free" if free else ""
        return {"theta": m["Ft"] @ theta, "u": m["Fu" + tag] @ theta,
                "sigma_xx": m["Fs" + tag] @ theta}  # fmt: skip

    def gather(self, theta):  # noqa: D102
        if self.comm.rank != 0:
            return None
        return self.x.reshape(-1, 1).copy(), np.array(theta, dtype=float)

    def scatter(self, x_ck, v_ck, out) -> bool:  # noqa: D102
        from scipy.spatial import cKDTree

        v_ck = np.asarray(v_ck, dtype=float)
        x_ck = np.asarray(x_ck, dtype=float).reshape(len(v_ck), -1)
        if x_ck.shape[1] != 1:
            raise ParameterError(
                f"checkpoint holds {x_ck.shape[1]}-D coordinates; this model is 1-D"
            )
        dist, idx = cKDTree(x_ck).query(self.x.reshape(-1, 1))
        out[:] = v_ck[idx]  # the exact dof, else the nearest checkpoint dof
        return bool(np.all(dist <= 1e-12))  # the same data on every rank: the same answer

    def operators_built(self) -> int:  # noqa: D102
        gap = self._units_gap.builds if self._Kb_gap is not None else 0
        kernel = int(self.cache[_BH["builds"]]) + int(self.cache_gap[_BH["builds"]])
        return self._units.builds + gap + kernel

    def describe(self) -> dict:  # noqa: D102
        d = dict(self.ops.describe)
        d["operators"] = (
            f"DOLFINx's assembled M, K + Bi B, b, p weights in band form (half bandwidth "
            f"{self.kb}), factorized per c by a band LU; the whole system on every rank"
        )
        return d

    def destroy(self) -> None:  # noqa: D102
        self._units.clear()
        if self._pvec is not None:
            self._pvec.destroy()
        if self.fe is not None:
            self.fe.destroy()


class CompiledFrogSlider1D(CompiledCoupler):
    """The 1-D FE frog-slider with its time loop compiled (:class:`BandedFEThermal`).

    The attributes and methods the writers use (``msh``, ``V``, ``theta``, ``heat``,
    ``want_fields``, :meth:`update_fields`) are those of
    :class:`~fe_frog.models.fe.problem.FrogSlider1D`.
    """

    def __init__(self, comm, scene, *, fields: bool | None = None,
                 setups: Setups | None = None) -> None:  # fmt: skip
        check_supported(scene.values)
        lib, reason = cloop.load(comm)  # collective: the same outcome on every rank
        if lib is None:
            raise ParameterError("engine = 'compiled': " + reason)
        v = scene.values
        if fields is None:
            fields = "fields" in v["outputs"] and v["fields"]
        self.want_fields = fields
        if setups is None:
            self._shared = False
            th = BandedFEThermal.build(comm, scene, fields, lib)
        else:
            self._shared = True
            th = setups.backend(comm, scene, fields, lib)
        self.fe = th.fe  # None: operators from the cache (no DOLFINx in this run)
        super().__init__(comm, scene, th)
        if self.fe is not None:
            self.msh, self.V, self.facet_tags = self.fe.msh, self.fe.V, self.fe.facet_tags
            self.heat, self.theta = self.fe.heat, self.fe.theta

    @property
    def pressure_mode(self) -> str:
        """``reaction`` or ``eq9``."""
        return self.th.ops.describe["pressure"]

    @property
    def elasticity(self):
        """The elasticity problem, if built (None from the cache)."""
        return None if self.fe is None else self.fe.elasticity

    def _model_arrays(self) -> tuple:
        return ()

    def _faces_arrays(self) -> np.ndarray:
        return self.th.right_vector()  # b_R: loop_faces.c's θ(+1) weights and right load

    def _row_count(self, n: int) -> int:
        return max(16, min(loop_layout.ROWS, ROW_BUDGET // (n + len(loop_layout.SBUF))))

    def _kernel(self, x_now, x_prev, Sn, Sp, ctl, mp, cnt, out, sbuf, res):
        th = self.th
        p = self._pointers(x_now, x_prev, Sn, Sp, ctl, mp, cnt, th.cache, th.cache_gap,
                           self._prm, self._lp, self._code, out, sbuf, res)  # fmt: skip
        run, n, rows, kb, lumped, slots = (self._lib.fe_frog_run_banded, th.n, self._rows,
                                           th.kb, int(th.lumped), th.slots)  # fmt: skip
        return lambda: run(p[0], p[1], n, *p[2:7], kb, lumped, th._p_Kb, th._p_Mb, th._p_vec,
                           p[7], slots, th._p_Kb_gap, p[8], p[9], p[10], p[11], p[12], rows,
                           p[13], p[14])  # fmt: skip

    def update_fields(self) -> dict:
        """θ and u of the current state as Functions (collective; output times only)."""
        return self.th.update_fields(self.now.theta, free=self.contact_open)

    def field_values(self) -> dict | None:
        """The fields of the current state as sorted arrays (the field maps), or None."""
        return self.th.field_values(self.now.theta, free=self.contact_open)

    def field_points(self) -> tuple[np.ndarray, np.ndarray]:
        """The x of the vertices and of the cell midpoints, sorted (with the field maps)."""
        m = self.th.ops.maps
        return m["xv"], m["xc"]

    def destroy(self) -> None:
        """Free the backend, unless it is shared (its :class:`Setups` frees it)."""
        if not self._shared:
            super().destroy()

    def describe(self) -> dict:  # noqa: D102
        d = super().describe()
        d["engine"] = (
            "compiled (C, cffi): the Python coupler's algorithm on DOLFINx's operators in "
            "band form (every rank runs the whole system)"
        )
        return d


class Setups:
    """The FE set-up that the runs of many scenes share: mesh, forms, band operators.

    Building it (DOLFINx's mesh and space, the forms from the JIT cache, the assembly, the
    extraction into band form) costs about as much as 50 ms of the compiled loop on the
    8-cell P2 model; a sweep varies mostly what it does not read (eps1, m0, gamma,
    tau_end, the loads, the step). Scenes that agree on :data:`SETUP_KEYS`, Bi and
    whether fields are written get the last set-up again, with no factorization left
    from the run before (:meth:`BandedFEThermal.fresh`): the same operators, entry for
    entry, so the same results. Collective as the models: every rank of ``comm`` asks
    for the same scenes in the same order. :meth:`close` frees it.
    """

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._backend: BandedFEThermal | None = None

    @staticmethod
    def key(scene, fields: bool) -> tuple:
        """What a set-up depends on (and the communicator it is on)."""
        v = scene.values
        return (bool(fields), float(scene.groups["Bi"]), *(repr(v[k]) for k in SETUP_KEYS))

    def backend(self, comm, scene, fields: bool, lib) -> BandedFEThermal:
        """The set-up of ``scene``: the last one if it is the same, fresh; else a new one."""
        key = self.key(scene, fields)
        if self._backend is not None and key == self._key and self._backend.comm is comm:
            self._backend.fresh()
            return self._backend
        self.close()
        self._backend = BandedFEThermal.build(comm, scene, fields, lib)
        self._key = key
        return self._backend

    def close(self) -> None:
        """Free the set-up kept (collective on its communicator)."""
        if self._backend is not None:
            self._backend.destroy()
        self._backend, self._key = None, None
