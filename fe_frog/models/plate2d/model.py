"""The 2-D plate frog-slider: the plate heat/pressure backend on the coupler.

:class:`PlateThermal` implements the :class:`~fe_frog.engine.coupler.Thermal` interface on the
cross-section x ∈ (-1, 1), z ∈ (0, A), A = H/L (plane strain across the width):

1. **heat** (:mod:`fe_frog.models.plate2d.heat2d`): the stage (M + c Kt) Θ = M r + c Bi h_T b +
   c κ f_P with the *local* frictional flux κ P(z), κ = γ F(ż) ż;
2. **elasticity** (:mod:`fe_frog.models.plate2d.elasticity2d`): u and the wall traction density
   P(z) from the reactions; 3. **pressure**: p̄ = (1/A) ∫ P dz, which drives the body (14).

**Flux coupling.** The flux shape s = P/p̄ is frozen within a stage, so the stage is affine
in the scalar g = κ p̄ exactly as in 1-D: Θ = Θ_hom + g Θ_unit(s) with (M + c Kt) Θ_unit =
c b_s, b_s,i = s_i ∫ v_i ds, and the coupler's scalar Newton solves the coupled body
stage. After the stage the coupler calls :meth:`PlateThermal.restage` with the stage's
mean pressure; the backend forms the stage's own pressure profile P = P_hom + g P_unit
(linear: no extra solve) and, if the frozen shape differs from P/p̄ by more than
``shape_tol`` (max norm) -- or the contact set changed -- it adopts the new shape/set
and the coupler solves the stage again (the history part Θ_hom is reused; only Θ_unit
and its pressure are recomputed). The shape is updated lazily: it is kept while it stays
within ``shape_tol`` of the consistent one, so Θ_unit stays cached per step size and a
step costs one heat and one elasticity solve, as in 1-D. ``shape_tol`` bounds the flux
error: |κ P − g s| ≤ shape_tol · g pointwise.

**A plate that leaves both walls** (``model = "plate2d"``, unilateral contact). The
coupler's contact events apply to the whole plate, as in 1-D: in contact the active set
is never emptied (the last nodes in contact are held, :meth:`PlateElasticity.update_contact`),
so p̄ of the held set turns negative where the plate lets go, and the coupler locates
that root (contact loss). While the plate is off both walls the set is empty (the gauge
of :mod:`fe_frog.models.plate2d.elasticity2d`), ``pressure`` returns the free plate's overlap
with the slot (:meth:`PlateElasticity.fit`, minus the clearance at each wall) and its
root is the located closure; the stages take the gap's operator (every wall node open).
Partial lift-off (some nodes open) stays inside the active set and is not an event.

**Heat across the open parts of the walls** (``Bi_gap`` ≠ Bi): the Robin coefficient is
Bi at the wall nodes in the active set and Bi_gap at the others (:class:`Heat2D`); the heat
operator follows the active set of the stage and is rebuilt only where that set changes.

Functionals are per unit height, so they compare with the 1-D model directly:
``integral`` = (1/A) ∫ θ dΩ, ``wall_sum`` = (1/A) ∫ (θ(-1, z) + θ(1, z)) dz.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.fem._dolfinx import MPI, PETSc, fem, ufl
from fe_frog.fem.linalg import SolveError
from fe_frog.models.fe.petsc_backend import FEModel, PETScThermal
from fe_frog.models.plate2d.elasticity2d import ROUNDOFF, PlateElasticity, WallState
from fe_frog.models.plate2d.exchange import PlateExchange
from fe_frog.models.plate2d.heat2d import Heat2D
from fe_frog.models.plate2d.layers import LayeredSlider, NodeLayers
from fe_frog.models.plate2d.mesh import LEFT, RIGHT, plate_aspect, plate_mesh
from fe_frog.models.plate2d.solvers import elastic_solver_kind, heat_solver_kind

__all__ = ["FrogSlider2D", "PlateThermal", "plate_aspect", "plate_mesh"]

#: Stage re-solves (shape or contact set updates) before giving up.
MAX_RESTAGES = 30


class _Unit:
    __slots__ = ("pbar", "state", "theta", "wall")

    def __init__(self, theta, state, wall):
        self.theta, self.state, self.wall = theta, state, wall
        self.pbar = state.pbar


class PlateThermal(PlateExchange, PETScThermal):
    """Heat, plane-strain elasticity and the wall pressure on the plate cross-section.

    Args:
        comm: communicator.
        scene: the scene (``model = "plate2d"`` and the [plate] keys).
        fields: whether fields are output.
    """

    model_name = "plate2d"
    own_contact = True  #: the per-node active set of PlateElasticity is the contact model
    #: the wall exchange is the heat operator's, node by node (Bi_gap, h(P), h(gap)): the
    #: coupler's wall model adds only the heat partition (fe_frog.engine.stages)
    own_exchange = True

    def __init__(self, comm: MPI.Comm, scene: Scene, *, fields: bool) -> None:
        v = scene.values
        self.comm = comm
        self.scene = scene
        self.fields = fields
        self.aspect = plate_aspect(scene)
        self.msh, self.facet_tags = self._make_mesh(comm, scene)
        self.W = fem.functionspace(self.msh, ("Lagrange", 1, (self.msh.geometry.dim,)))
        self.V, v_to_w = self.W.sub(0).collapse()
        ds = ufl.Measure("ds", domain=self.msh, subdomain_data=self.facet_tags)
        self.heat = Heat2D(
            self.V, ds((LEFT, RIGHT)), scene.groups["Bi"],
            solver=heat_solver_kind(v["heat_solver"], self.msh.geometry.dim),
            rtol=v["ksp_rtol"],
        )  # fmt: skip
        self.el = self._make_elasticity(np.asarray(v_to_w))
        unilateral = v["contact"] == "unilateral"
        #: whole-plate contact loss and closure are the coupler's events (2-D and 3-D plate)
        self.events = unilateral
        self.own_contact = not self.events
        self.open = False  #: off both walls (the coupler's contact_open, mirrored)
        Bi = scene.groups["Bi"]
        self.Bi_gap = Bi if v["Bi_gap"] is None else float(v["Bi_gap"])
        #: the open wall nodes exchange with Bi_gap (a Robin operator per active set)
        self.gap_exchange = unilateral and self.Bi_gap != Bi
        if self.gap_exchange:
            self.heat.enable_gap(self.Bi_gap)
        #: a wall model per wall node: conducting layers, walls that differ (plate2d.layers)
        self.layers = NodeLayers.make(self, scene)
        self._init_exchange(v, Bi)  # h(P), h(gap) node by node (fe_frog.models.plate2d.exchange)
        self.stage_hT: float | None = None  #: the stage's wall temperature (FrogSlider2D)
        self._heat_sets: set = set()  # the open sets whose operator this stage has used
        self.heat_lagged = 0  #: stages that kept their heat operator (a cycling set)
        self.shape_tol = float(v["shape_tol"])
        self.s = np.ones(self.el.wall.size)  # the frozen flux shape P/p̄ on the wall dofs
        self.shape_version = 0
        self.shape_updates = 0
        self.contact_updates = 0
        self.restages = 0
        self._b_s = self.heat.b.copy()
        self._units: OrderedDict = OrderedDict()
        self._unit_builds = 0
        self._unit_last: _Unit | None = None
        self._hom: dict = {}
        self._hom_state: WallState | None = None
        self._redo = False
        self._stage_restages = 0
        self._u_hom = self.el.A_full.createVecRight()
        self._u_unit = self.el.A_full.createVecRight()
        self._u_hom.set(0.0)
        self._u_unit.set(0.0)
        self._init_work()
        self._hom_copy = self.vector()
        self._r_copy = self.vector()
        self._zero = self.vector()  # the unit response while off the walls (unused: g = 0)
        self._zero.set(0.0)
        self.theta = fem.Function(self.V, name="theta")
        #: friction shear on the walls in slip (``friction_shear``; docs/thermal-contact.md)
        self.friction_shear = bool(v.get("friction_shear", False))
        self.reshears = 0
        if self.friction_shear:
            self.el.enable_shear(v["drive_point"] or "bottom", self.facet_tags)

    @property
    def shear_F(self) -> float:
        """The frozen friction coefficient of the wall shear (0: normal-only)."""
        return self.el.shear_F

    def set_shear(self, F: float, drive: float) -> None:
        """The stage's wall-shear coefficient F and drive m0 h_F (0, 0: normal-only, stick)."""
        self.el.shear_F, self.el.shear_drive = float(F), float(drive)

    def reshear(self, F: float) -> bool:
        """The stage's own F differs from the frozen one: adopt it and solve the stage again."""
        self.el.shear_F = float(F)
        self.reshears += 1
        return self._redo_stage("the friction shear")

    def _redo_stage(self, what: str) -> bool:
        """Count a stage re-solve (``what`` did not settle) and ask for it; True."""
        self.restages += 1
        self._stage_restages += 1
        if self._stage_restages > MAX_RESTAGES:
            raise SolveError(
                f"plate2d: {what} did not settle in {MAX_RESTAGES} stage re-solves "
                f"(shape_tol = {self.shape_tol:g}); reduce dt"
            )
        self._redo = True
        return True

    def _make_mesh(self, comm: MPI.Comm, scene: Scene):
        """The mesh and facet tags (the 3-D model overrides it)."""
        return plate_mesh(comm, scene)

    def _make_elasticity(self, v_to_w: np.ndarray) -> PlateElasticity:
        """Plane strain, or generalized plane strain (``plane``; the 3-D model overrides it)."""
        v = self.scene.values
        cls = PlateElasticity
        if v["plane"] == "generalized":
            from fe_frog.models.plate2d.generalized import GeneralizedPlateElasticity as cls
        return cls(
            self.W, self.V, v_to_w, self.facet_tags, self.heat.b,
            aspect=self.aspect, nu=self.scene.params.nu1, ends=v["ends"], contact=v["contact"],
            solver=elastic_solver_kind(v["elastic_solver"], 0, 2).kind, rtol=v["ksp_rtol"],
            contact_tol=v["contact_tol"],
        )  # fmt: skip

    # ------------------------------------------------------------- vectors
    def set_initial(self, out: PETSc.Vec) -> None:  # noqa: D102
        super().set_initial(out)
        self._reset_from(out)

    def _reset_from(self, theta: PETSc.Vec) -> None:
        """Contact set (all in contact, then active-set iterations) and shape from θ."""
        self.el.set_all_active()
        st = self.el.solve_contact(theta)
        self._set_shape(st, force=True)
        self.open = False
        if self.node_exchange is not None:
            self._exchange_from(st)
        self._sync_heat()

    # ------------------------------------------------------------- contact phases
    def _set_empty(self) -> bool:
        """Whether no wall node is in contact (collective)."""
        return not self.el._any(self.el.active)

    def _sync_heat(self) -> None:
        """The heat operator of the current active set: Bi_gap at the open wall nodes."""
        if self.node_exchange is not None:  # h(P), h(gap) (inside the layers' κ_i too)
            return self._sync_exchange()
        if self.layers is not None:  # κ_i of each node's wall model
            return self.layers.sync()
        if not self.gap_exchange:
            return
        act = self.el.active
        if not self.el._any(~act):
            self.heat.set_open(None, None)
        else:
            self.heat.set_open(self.el._key(), self.el.wall[~act])
        self._hom = {}  # Θ_hom of another operator is not reused

    def _free_overlaps(self, g: float) -> bool:
        """The set would empty: does the stage's θ, free of the walls, overlap the slot?

        If it does, the plate cannot leave (the full active-set step overshot, e.g. from
        every node at a closure), and the set becomes the overlapped nodes; if not, the
        held set stays and its p̄ < 0 is the coupler's contact loss. So loss and closure
        both follow :meth:`PlateElasticity.fit` and cannot chatter against each other.
        """
        theta = self._w1
        self._hom_copy.copy(theta)
        theta.axpy(g, self._unit_last.theta)
        held = self.el.active.copy()
        self.el.active[:] = False
        _, st = self.el.solve(theta)
        floor = ROUNDOFF * st.scale  # an overlap at round-off is a plate that fits
        if self.el.fit(st) > floor:
            self.el.active = st.pen > floor
            return True
        self.el.active = held
        return False

    def _restage_heat(self) -> None:
        """The heat operator after an active-set update inside a stage.

        It follows the new set unless this stage has had that set's operator already: then
        the exchange and the contact set are cycling (a node in contact is cooled or
        heated more, which moves it off the wall, and back), and the operator is kept for
        the rest of the stage while the elastic active set settles for the stage's θ
        (counted: ``describe()["heat_set_lagged"]``).
        """
        if not self.gap_exchange or self.node_exchange is not None:
            return  # (the per-node exchange follows the set in restage)
        key = self.el._key() if self.el._any(~self.el.active) else None
        if key in self._heat_sets:
            if key != self.heat.open_key:
                self.heat_lagged += 1
            return
        self._heat_sets.add(self.heat.open_key)
        self._heat_sets.add(key)
        self._sync_heat()

    def set_open(self, is_open: bool, theta: PETSc.Vec) -> None:
        """Enter (True) or leave the phase off both walls, at a located event (collective).

        Loss: the set is emptied (the gauge). Closure: the wall nodes the free expansion
        overlaps (to round-off) and a uniform flux shape. It is not iterated here: at the
        located instant the overlap is at the root finder's tolerance and the reactions
        are at round-off, so P/p̄ is not defined yet; the next stage's active-set and
        shape updates (on a step's worth of pressure) settle them.
        """
        if not self.events or is_open == self.open:
            return
        self.open = is_open
        self.el.active[:] = False
        if not is_open:
            _, st = self.el.solve(theta)
            floor = ROUNDOFF * st.scale
            self.el.active = st.pen > -floor
            self.s[:] = 1.0
            self._apply_shape()
        self.el._recent.clear()
        self._redo = False
        self._hom = {}
        self._exchange_phase(theta)  # the nodal P or gap of the new phase
        self._sync_heat()

    def gap_exchange_heat(self, theta: PETSc.Vec, hT: float) -> float:
        """The open nodes' exchange beyond Bi's, per unit wall (0 with all in contact)."""
        if not self.gap_exchange:
            return 0.0
        return self.heat.gap_exchange(theta, hT) / self.wall_measure

    # ------------------------------------------------------------- flux shape
    def _shape_of(self, st: WallState) -> np.ndarray | None:
        """P/p̄, or None when p̄ is too small (relative to max |P|) to define a shape."""
        pmax = self.comm.allreduce(float(np.max(np.abs(st.P), initial=0.0)), op=MPI.MAX)
        if not st.pbar > 1e-6 * pmax or not st.pbar > max(1e-300, 1e3 * ROUNDOFF * st.scale):
            return None  # (and P at round-off: a plate just touching or leaving the walls)
        return st.P / st.pbar

    def _set_shape(self, st: WallState, *, force: bool = False) -> bool:
        s = self._shape_of(st)
        if s is None:
            if force:
                self.s[:] = 1.0
                self._apply_shape()
            return False
        change = self.comm.allreduce(float(np.max(np.abs(s - self.s), initial=0.0)), op=MPI.MAX)
        if not force and change <= self.shape_tol:
            return False
        self.s = s
        self._apply_shape()
        return True

    def _apply_shape(self) -> None:
        self.shape_version += 1
        self._b_s.set(0.0)
        self._b_s.array[self.el.wall] = self.el.m * self.s
        self._clear_units()

    def _clear_units(self) -> None:
        for u in self._units.values():
            u.theta.destroy()
        self._units.clear()

    # ------------------------------------------------------------- stages
    def stage_hom(self, c, r, q, out, *, keep) -> None:  # noqa: D102
        h = self._hom
        if (self._redo and h.get("c") == c and h.get("q") == q and r.equal(self._r_copy)
                and h.get("heat") == self.heat.open_key):  # fmt: skip
            self._hom_copy.copy(out)  # the history part does not depend on the shape/contact
            h["reuse"] = True
            return
        if not self._redo:  # a new stage (not a re-solve of this one)
            self._stage_restages = 0
            self._heat_sets = set()
            self._sync_heat()
        self._redo = False
        self.heat.solve_stage(c, r, q, out, keep=keep, hT=self.stage_hT)
        r.copy(self._r_copy)
        out.copy(self._hom_copy)
        self._hom = {"c": c, "q": q, "reuse": False, "key": None, "heat": self.heat.open_key}

    def stage_hom_open(self, c, r, q, out, *, keep) -> None:
        """A stage off both walls: every wall node exchanges with Bi_gap (its own operator)."""
        self.stage_hom(c, r, q, out, keep=keep)

    def pressure(self, theta) -> float:
        """p̄ of the active set; off both walls (empty set) the overlap with the slot.

        The overlap (:meth:`PlateElasticity.fit`) is minus the clearance at each wall while
        the plate fits, and turns positive where it would touch: the reaction the
        coupler's closure event looks for, as the 1-D models' reaction of the open plate.
        """
        if self.events and self._set_empty():
            _, st = self.el.solve(theta, self._u_hom)
            self._hom_state = st
            self._hom["key"] = None
            return float(self.el.fit(st))
        h = self._hom
        key = (self.el._key(), self.el.shear_F, self.el.shear_drive)
        if h.get("reuse") and h.get("key") == key and theta.equal(self._hom_copy):
            return float(self._hom_state.pbar)  # a re-solved stage after a shape-only update
        _, st = self.el.solve(theta, self._u_hom)  # the last stage's u: a good start for CG
        self._hom_state = st
        h["key"] = key
        return float(st.pbar)

    def _build_unit(self, c: float, keep: bool) -> _Unit:
        vec = self.vector()
        self.heat.response(c, self._b_s, vec, keep=keep)
        _, st = self.el.solve(vec, self._u_unit, drive=False)
        self._unit_builds += 1
        return _Unit(vec, st, self.wall_sum(vec))

    def unit(self, c, *, keep):  # noqa: D102
        if self.open:  # no friction off the walls: the coupler adds 0 times it
            return self._zero, 0.0, 0.0
        key = (c, self.shape_version, self.el._key(), self.el.shear_F, self.heat.open_key)
        u = self._units.get(key)
        if u is None:
            u = self._build_unit(c, keep)
            self._units[key] = u
            if len(self._units) > 8:
                _, old = self._units.popitem(last=False)
                old.theta.destroy()
        else:
            self._units.move_to_end(key)
        self._unit_last = u
        return u.theta, u.pbar, u.wall

    def restage(self, p: float) -> bool:
        """Update the flux shape/contact set from the stage's own pressure; True: redo it."""
        if self.open:  # off both walls: the set stays empty until the located closure
            if self.node_exchange is not None and self._exchange_restage(self._hom_state):
                return self._redo_stage("the wall exchange h(gap)")
            self._stage_restages = 0
            self._redo = False
            return False
        hom, unit = self._hom_state, self._unit_last
        g = (p - hom.pbar) / unit.pbar if unit.pbar != 0.0 else 0.0
        total = hom.combine(g, unit.state)
        contact_changed = self.el.update_contact(total, hold=self.events)
        if self.el.held and self._free_overlaps(g):
            contact_changed = True
        shape_changed = self._set_shape(total)
        if contact_changed:
            self.contact_updates += 1
            self._restage_heat()
        if shape_changed:
            self.shape_updates += 1
        moved = self._exchange_after(total, contact_changed)  # h(P(z)), h(gap(z))
        if not (contact_changed or shape_changed or moved):
            self._stage_restages = 0
            self._redo = False
            return False
        return self._redo_stage("flux shape / contact set / wall exchange")

    # ------------------------------------------------------------- functionals
    @property
    def wall_measure(self) -> float:
        """The measure of one wall by which the functionals are normalized: A (3-D: Wa A)."""
        return self.aspect

    def wall_sum(self, theta) -> float:  # noqa: D102
        return self.heat.b.dot(theta) / self.aspect

    def integral(self, theta) -> float:  # noqa: D102
        return self.heat.mvec.dot(theta) / self.aspect

    # ------------------------------------------------------------- checkpoints
    def scatter(self, x_ck, v_ck, out) -> bool:  # noqa: D102
        exact = super().scatter(x_ck, v_ck, out)
        self._reset_from(out)
        return exact

    # ------------------------------------------------------------- fields
    def update_fields(self, theta: PETSc.Vec, *, free: bool = False) -> dict:
        """θ, u (current contact set) as Functions (collective; output times only).

        ``free`` (off both walls): the set is empty then, so u is already the free
        thermal expansion in the gauge of :mod:`fe_frog.models.plate2d.elasticity2d`.
        """
        theta.copy(self.theta.x.petsc_vec)
        self.theta.x.scatter_forward()
        u = self.el.displacement(theta)
        return {"theta": self.theta, "u": u}

    #: the wall-node coordinates of :meth:`wall_profile` (attributes of the elasticity)
    wall_coords: tuple[str, ...] = ("z",)

    @staticmethod
    def _wall_order(xz: np.ndarray) -> np.ndarray:
        """The order of one wall's rows by their :attr:`wall_coords` (columns of ``xz``)."""
        return np.argsort(xz[:, 0], kind="stable")

    def wall_profile(self, theta: PETSc.Vec) -> dict | None:
        """P(z), gap(z), θ(z) on both walls, gathered and sorted by z on rank 0."""
        _, st = self.el.solve(theta)
        el = self.el
        th = theta.array_r[el.wall]
        coords = [getattr(el, c) for c in self.wall_coords]
        rows = np.column_stack([el.sgn, *coords, st.P, np.maximum(-st.pen, 0.0), th])
        allrows = self.comm.gather(rows, root=0)
        if self.comm.rank != 0:
            return None
        rows = np.concatenate(allrows)
        out = {"pbar": st.pbar}
        k = 1 + len(coords)  # the first column after the coordinates
        for name, s in (("left", 1.0), ("right", -1.0)):
            w = rows[rows[:, 0] == s]
            w = w[self._wall_order(w[:, 1:k])]
            out[name] = {c: w[:, 1 + i] for i, c in enumerate(self.wall_coords)}
            out[name].update({"P": w[:, k], "gap": w[:, k + 1], "theta": w[:, k + 2]})
        return out

    def operators_built(self) -> int:  # noqa: D102
        return self.heat.operators_built + self.el.builds

    def describe(self) -> dict:  # noqa: D102
        v = self.scene.values
        return {
            "name": self.model_name,
            "pressure": "reaction",
            "dofs": int(self.V.dofmap.index_map.size_global),
            "dofs_elastic": int(2 * self.W.dofmap.index_map.size_global),
            "cells": int(self.msh.topology.index_map(2).size_global),
            "aspect": self.aspect,
            "ends": v["ends"],
            "plane": v["plane"] or "strain",
            "contact": v["contact"],
            **({"Bi_gap": self.Bi_gap, "open_heat_operators": self.heat.open_builds,
                "heat_set_lagged": self.heat_lagged} if self.gap_exchange else {}),
            "mesh": v["plate_mesh"],
            "heat_solver": self.heat.solver_kind,
            "elastic_solver": self.el.solver_kind,
            "shape_tol": self.shape_tol,
            "shape_updates": self.shape_updates,
            "contact_updates": self.contact_updates,
            "stage_resolves": self.restages,
            **({"friction_shear": {"drive_point": self.el.shear_point,
                                   "shear_updates": self.reshears,
                                   "shear_iterations": self.el.shear_iterations}}
               if self.friction_shear else {}),
            **({"exchange": self.node_exchange.describe()} if self.node_exchange else {}),
            **({"wall_layers": self.layers.describe()} if self.layers is not None else {}),
            "unit_builds": self._unit_builds,
            "heat_solves": self.heat.solves,
            "elastic_solves": self.el.solves,
            "heat_iterations": self.heat.iterations,
            "elastic_iterations": self.el.iterations,
            "computed": ["heat (2-D FE)", "plane-strain elasticity every stage (reactions)"],
            "skipped": [] if self.fields else ["fields (the scene outputs series only)"],
        }

    def destroy(self) -> None:  # noqa: D102
        self._clear_units()
        self.heat.destroy()
        self.el.destroy()
        super().destroy()
        for w in (self._hom_copy, self._r_copy, self._b_s, self._u_hom, self._u_unit, self._zero):
            w.destroy()


class FrogSlider2D(LayeredSlider, FEModel):
    """The 2-D plate frog-slider: the coupler on :class:`PlateThermal` (``model = "plate2d"``)."""

    backend = PlateThermal

    @property
    def field_writer(self):
        """The writer class of this model's fields (XDMF + wall profiles)."""
        from fe_frog.models.plate2d.writer import PlateFieldWriter

        return PlateFieldWriter

    def wall_profile(self) -> dict | None:
        """P(z) etc. of the current state on rank 0 (collective)."""
        return self.fe.wall_profile(self.now.theta)

    # ------------------------------------------------------------- whole-plate contact
    def _stage_solve(self, i, spec, dt, stages, mode, keep):
        """A coupler stage, with the wall temperature handed to the backend first.

        With open wall nodes in contact (``Bi_gap`` ≠ Bi), the exchange of the stage is
        Bi's plus the open nodes' difference, which the coupler's Bi (2 h_T − θ_w) lacks:
        it is added to the stage's heat increment (and taken from the walls' ledger), so
        the energy balance stays exact.
        """
        hT = self.h_T(self.tau + spec.tfac * dt)
        self.fe.stage_hT = hT
        Y = super()._stage_solve(i, spec, dt, stages, mode, keep)
        # off both walls without a wall model the coupler's open stage counts Bi_gap itself;
        # the wall model takes the operator's Bi there too (``own_exchange``)
        if not self.contact_open or self.walls is not None:
            extra = self.fe.gap_exchange_heat(Y.theta, hT)
            if extra != 0.0:
                Y.dQ += spec.cfac * dt * extra
                Y.Q = self.now.Q + Y.dQ
                if Y.ext is not None:  # the walls' ledger: that heat left the walls
                    Y.ext["dWin"] -= spec.cfac * dt * extra
                    Y.ext["Win"] = self.now.ext["Win"] + Y.ext["dWin"]
        return Y

    def reset_state(self, *, zd: float, z: float = 0.0, tau: float = 0.0) -> None:  # noqa: D102
        super().reset_state(zd=zd, z=z, tau=tau)
        self.contact_open = bool(self.contact_open)  # (a NumPy p̄ < 0 is a numpy.bool_)
        self.fe.set_open(self.contact_open, self.now.theta)

    def set_state(self, st) -> None:  # noqa: D102
        if st.contact_open and self.unilateral:
            self.fe.set_open(True, st.now.theta)
        super().set_state(st)
        self.fe.set_open(self.contact_open, self.now.theta)

    def _switch_contact(self, event: str) -> None:
        super()._switch_contact(event)
        self.fe.set_open(self.contact_open, self.now.theta)
