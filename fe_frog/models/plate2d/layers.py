"""A wall model behind every wall node of the plates: conducting layers, walls that differ.

``wall = "conducting"``, ``heat_partition = "contact"`` and ``wall_right`` in ``model =
"plate2d"`` / ``"plate3d"`` (docs/thermal-contact.md §9, §11). The 1-D algebra of
:meth:`~fe_frog.physics.walls.Walls.face` carries over node by node: for a frozen exchange
h_i a wall gives the plate at wall node i the flux

    φ_i = α_i + β_i g_i − κ_i θ_i,        g_i = g s_i (the local frictional flux),

sink: κ = h, α = h h_T, β = η; conducting layer (its stage surface temperature
θ_s = S_i + U φ_w eliminated): κ = h/(1 + U h), α = κ S_i, β = η + κ U (1 − η); perfect
contact (``"contact"``): κ = 1/U, α = S_i/U, β = 1. h_i is ``Bi_contact`` (default Bi) at
the nodes in contact and ``Bi_gap`` at the open ones (η = 0 there): constants give κ_i one
value per (contact set, c) and side; laws (h(P_i), h(gap_i), per face) come from
:class:`~fe_frog.models.plate2d.exchange.NodeExchange`, whose stage iteration forms an
operator per h.

**The plate's stage.** The Robin term is lumped, node by node: K + diag(m_i κ_i) (m_i =
∫ v_i ds; the heat operator of :meth:`Heat2D.set_layers`, one per (contact set, c)), its
load the nodal m_i α_i (:attr:`Heat2D.wall_load`, per stage: S_i is each node's own layer
history), and the frictional load m_i s_i scaled by β_i (the unit response). The stage is
then affine in the scalar g as always: the coupler's body Newton solves it unchanged.
With uniform wall fields the lumped and the consistent Robin terms are the same (equal row
sums), so the held plate is the 1-D FE model.

**The layers.** Every owned wall node has a layer; all the layers of one side share one
tridiagonal factorization per c (:meth:`WallLayer.stage_hom_many`: the nodes' histories
are the columns of one right-hand side). After the stage each layer takes
φ_w,i = g_i − φ_i at its face. The snapshots' wall part holds them as 2-D arrays
(``ext["layer"]``, and ``ext["layer_R"]`` for a right wall of its own), the ledger sums
m_i-weighted fluxes by the plate's wall measure, as the plate's functionals are. A state
(a checkpoint) gathers the layers with their nodes' coordinates, so a restart finds each
node's own layer on any number of ranks. No DOLFINx here (the plate's heat operator does
the assembly).
"""

from __future__ import annotations

import numpy as np

from fe_frog.physics.walls import Walls

__all__ = ["LayeredSlider", "NodeLayers"]


class _Side:
    """The wall nodes of one wall model: their indices in the plate's wall arrays."""

    def __init__(self, key: str, idx: np.ndarray, model: Walls) -> None:
        self.key, self.idx, self.model = key, idx, model
        self.layer = model.layer
        self.h_closed = model.exchange(False, 0.0)  # constants (check_scene)
        self.h_open = model.exchange(True, 0.0)
        self.U = 0.0
        self.hom: np.ndarray | None = None  # the stage's layers without contact flux
        self.rl: np.ndarray | None = None  # the stage's layer history
        self.unit: np.ndarray | None = None


class NodeLayers:
    """The wall models behind the wall nodes of a plate (see the module docstring).

    Args:
        plate: the :class:`~fe_frog.models.plate2d.model.PlateThermal` (its ``el``, ``heat``).
        scene: the scene.
    """

    @staticmethod
    def make(plate, scene) -> NodeLayers | None:
        """The layers the scene asks for, or None (sink walls alike: the node exchange)."""
        v = scene.values
        if v["wall"] != "conducting" and v.get("wall_right") is None:
            return None
        return NodeLayers(plate, scene)

    def __init__(self, plate, scene) -> None:
        self.plate = plate
        self.comm = plate.comm
        el = plate.el
        walls = Walls(scene)
        n = el.wall.size
        if walls.right is None:
            self.sides = [_Side("layer", np.arange(n), walls)]
        else:
            self.sides = [_Side("layer", np.flatnonzero(el.sgn > 0.0), walls),
                          _Side("layer_R", np.flatnonzero(el.sgn < 0.0), walls.right)]  # fmt: skip
        self.m = el.m
        self.xyz = plate.V.tabulate_dof_coordinates()[el.wall].copy()
        self.S = np.zeros(n)
        self.kap = np.zeros(n)
        self.alpha = np.zeros(n)
        self.beta = np.zeros(n)
        self.share = np.zeros(n)  # the part of g_i counted as the plate's (W)
        self.c: float | None = None
        self.hT = 0.0
        self.builds = 0  #: operators (contact set, c) formed
        self.nodes = self.comm.allreduce(int(n))  #: wall nodes (with a wall model each)
        plate.heat.enable_layers()
        plate.gap_exchange = True  # the heat operator follows the contact set

    # ------------------------------------------------------------- snapshots
    def new_ext(self, ledger: tuple[str, ...]) -> dict:
        """A snapshot's wall part: each side's layers (rows: its nodes) and the ledger."""
        ext: dict = {}
        for sd in self.sides:
            lay = sd.layer
            ext[sd.key] = (np.full((sd.idx.size, lay.n + 1), sd.model.theta0)
                           if lay is not None else None)  # fmt: skip
        for k in ledger:
            ext[k] = ext["d" + k] = 0.0
        return ext

    def _sum(self, *vals: float) -> np.ndarray:
        from mpi4py import MPI

        out = np.array(vals, dtype=float)
        self.comm.Allreduce(MPI.IN_PLACE, out, op=MPI.SUM)
        return out / self.plate.wall_measure

    def stored_heat(self, ext: dict) -> float:
        """The heat stored in the layers of a snapshot, per unit wall (collective)."""
        h = 0.0
        for sd in self.sides:
            if sd.layer is not None:
                h += float(self.m[sd.idx] @ sd.layer.heat_many(ext[sd.key]))
        return float(self._sum(h)[0])

    def globalize(self, ext: dict) -> None:
        """Each side's layers of all ranks, sorted by their nodes' coordinates (collective)."""
        for sd in self.sides:
            if sd.layer is None:
                continue
            x = np.concatenate(self.comm.allgather(self.xyz[sd.idx]))
            rows = np.concatenate(self.comm.allgather(ext[sd.key]))
            order = np.lexsort(x.T[::-1])
            ext[sd.key], ext[sd.key + "@x"] = rows[order], x[order]

    def globalize_plate(self, ext: dict) -> None:
        """The plate's frozen flux shape and contact set per wall node, gathered (collective).

        They are the plate's state beside θ (re-derived from θ they may differ in the last
        bits, docs/plate2d.md §8): kept in the checkpoint, a restart is the run bit for bit.
        """
        el = self.plate.el
        x = np.concatenate(self.comm.allgather(self.xyz))
        order = np.lexsort(x.T[::-1])
        ne = self.plate.node_exchange
        vals = [("shape", self.plate.s), ("active", el.active.astype(float))]
        if ne is not None and ne.x is not None:  # the nodal P/gap of the laws' h
            vals.append(("hx", ne.x))
        for key, val in vals:
            ext[key] = np.concatenate(self.comm.allgather(val))[order]
        ext["shape@x"] = x[order]

    def localize_plate(self, ext: dict) -> bool:
        """Restore :meth:`globalize_plate`'s shape and contact set; False if not there."""
        from scipy.spatial import cKDTree

        x = ext.pop("shape@x", None)
        shape, active = ext.pop("shape", None), ext.pop("active", None)
        hx = ext.pop("hx", None)
        if x is None:
            return False
        x = np.asarray(x, dtype=float).reshape(len(shape), -1)
        _, idx = cKDTree(x).query(self.xyz)
        pl = self.plate
        pl.el.active = np.asarray(active, dtype=float)[idx] > 0.5
        pl.s = np.asarray(shape, dtype=float)[idx].copy()
        if hx is not None and pl.node_exchange is not None:
            pl.node_exchange.x = np.asarray(hx, dtype=float)[idx].copy()
        pl._apply_shape()
        pl._hom = {}
        return True

    def localize(self, ext: dict) -> None:
        """The rows of :meth:`globalize` back at this rank's nodes (by coordinates)."""
        from scipy.spatial import cKDTree

        for sd in self.sides:
            x = ext.pop(sd.key + "@x", None)
            if x is None or sd.layer is None:
                continue
            x = np.asarray(x, dtype=float).reshape(len(ext[sd.key]), -1)
            _, idx = cKDTree(x).query(self.xyz[sd.idx])
            ext[sd.key] = np.asarray(ext[sd.key], dtype=float)[idx].copy()

    # ------------------------------------------------------------- the stage
    def begin(self, c: float, t: float, hT: float, sources) -> None:
        """A stage of coefficient c at time t: each layer's stage without contact flux.

        ``sources``: (weight, snapshot ext) of the scheme's history. Gives S_i (the
        layers' surface temperature, h_T for a sink) and U (the unit response) per side.
        """
        self.c, self.hT = c, hT
        for sd in self.sides:
            lay = sd.layer
            if lay is None:
                self.S[sd.idx] = hT
                sd.U = 0.0
                continue
            rl = np.zeros((sd.idx.size, lay.n + 1))
            for a, ext in sources:
                rl += a * ext[sd.key]
            hom = np.empty_like(rl)
            lay.stage_hom_many(c, rl, sd.model.theta_far(t), hom)
            sd.rl, sd.hom, sd.unit = rl, hom, lay.unit(c)
            sd.U = float(sd.unit[0])
            self.S[sd.idx] = hom[:, 0]

    def sync(self, h: np.ndarray | None = None, version=None) -> None:
        """κ, α, β per node for the current contact set; the plate's operator and load.

        ``h``: the exchange per wall node of the laws (``Bi_contact``, ``Bi_gap_law``:
        :class:`~fe_frog.models.plate2d.exchange.NodeExchange`), ``version`` its key (the
        same on every rank); None: each face's constants. Collective (the contact set's
        key). Before the first stage there is nothing to do.
        """
        if self.c is None:
            return
        pl = self.plate
        el = pl.el
        act = el.active
        for sd in self.sides:
            i = sd.idx
            a = act[i]
            h_i = np.where(a, sd.h_closed, sd.h_open) if h is None else h[i]
            eta = np.where(a, sd.model.eta, 0.0)
            S = self.S[i]
            if sd.layer is None:
                kap, beta = h_i, eta
            else:
                U = sd.U
                kap = h_i / (1.0 + U * h_i)
                beta = eta + kap * U * (1.0 - eta)
                if sd.model.perfect:
                    kap = np.where(a, 1.0 / U, kap)
                    beta = np.where(a, 1.0, beta)
            self.kap[i], self.alpha[i], self.beta[i] = kap, kap * S, beta
            self.share[i] = np.where(a, 1.0 if sd.model.perfect else sd.model.eta, 0.0)
        open_key = el._key() if el._any(~act) else None
        if version is not None:  # the operator (and the plate's unit responses) of this h
            open_key = ("h", version, open_key)
        before = pl.heat.open_builds
        pl.heat.set_layers(open_key, ("layers", open_key, self.c), el.wall, self.m * self.kap,
                           self.beta)  # fmt: skip
        self.builds += pl.heat.open_builds - before
        pl.heat.wall_load.array[el.wall] = self.m * self.alpha
        pl._hom = {}  # Θ_hom of another load is not reused

    def finish(self, Y, g: float) -> dict:
        """After the stage: each layer takes its flux; the ledger's rates (collective).

        Returns the rates per unit wall: ``plate`` (heat into the plate), ``share`` (its
        part counted as frictional heat, W), ``fric``, ``win``, ``far`` and the right
        side's ``winR``, ``farR``.
        """
        pl = self.plate
        th = Y.theta.array_r[pl.el.wall]
        gi = g * pl.s
        phi = self.alpha + self.beta * gi - self.kap * th
        phw = gi - phi
        m = self.m
        far = np.zeros(m.size)
        for sd in self.sides:
            if sd.layer is None:
                continue
            lay_new = Y.ext[sd.key]
            np.add(sd.hom, phw[sd.idx, None] * sd.unit[None, :], out=lay_new)
            far[sd.idx] = sd.layer.far_flux_many(self.c, sd.rl, lay_new)
        right = self.sides[-1].idx if len(self.sides) > 1 else np.zeros(0, dtype=int)
        s = self._sum(m @ phi, m @ (self.share * gi), m @ gi, m @ phw, m @ far,
                      m[right] @ phw[right], m[right] @ far[right])  # fmt: skip
        return dict(zip(("plate", "share", "fric", "win", "far", "winR", "farR"), s, strict=True))

    def describe(self) -> dict:
        """For the summary: the wall nodes, their walls, the operators formed (no collective)."""
        return {"wall_nodes": self.nodes, "layer_operators": self.builds,
                "sides": [sd.key for sd in self.sides]}  # fmt: skip


class LayeredSlider:
    """The coupler's side of :class:`NodeLayers` (a mixin of the plates' couplers)."""

    def _new_ext(self) -> dict:
        lay = getattr(self.th, "layers", None)
        if lay is None:
            return super()._new_ext()
        self.walls.node_heat = lay.stored_heat  # the layers' heat is the plate's to sum
        return lay.new_ext(self.walls.ledger)

    def _stage_solve(self, i, spec, dt, stages, mode, keep):
        lay = getattr(self.th, "layers", None)
        if lay is not None:
            t = self.tau + spec.tfac * dt
            src = [(a, self._source(name, stages).ext) for name, a in spec.sources]
            lay.begin(spec.cfac * dt, t, self.h_T(t), src)
        return super()._stage_solve(i, spec, dt, stages, mode, keep)

    def _layers_stage(self, i, spec, Y, c, t, hT, hF, z_r, zd_r, dW_r, dQ_r, P_hom, wall_hom,
                      unit, P_unit, wall_unit, stages, mode):  # fmt: skip
        """Steps 2-4 of a stage with the nodes' wall models (the plate solved their algebra)."""
        th = self.th
        now = self.now
        led = self._ledger_sources(spec, stages, now, self.walls.ledger)
        prior = stages[i - 1] if i > 0 else now
        gap = self.contact_open
        if gap:
            w = self.velocity_drive(t) if self.velocity_drive is not None else (
                zd_r + c * self.eps1 * self.m0 * hF)  # fmt: skip
            P = g = F = 0.0
            dG = 1.0
        else:
            P, (w, P, g, F, dG, _) = self._contact_phase(t, mode, zd_r, c, hF, P_hom, P_unit,
                                                         prior.zd, None)  # fmt: skip
        th.axpy(Y.theta, g, unit)
        q = th.layers.finish(Y, g)
        Y.zd = w
        Y.z = z_r + c * w
        Y.wall = wall_hom + g * wall_unit
        Y.dW = dW_r + c * q["share"]
        Y.dQ = dQ_r + c * (q["plate"] - q["share"])
        Y.W, Y.Wc = now.W + Y.dW, 0.0
        Y.Q, Y.Qc = now.Q + Y.dQ, 0.0
        Y.p, Y.g, Y.F, Y.hF, Y.dG, Y.hT = P, g, F, hF, dG, hT
        Y.reaction = P if not gap else P_hom
        rates = {"Fric": q["fric"], "Win": q["win"], "Far": q["far"], "WinR": q["winR"],
                 "FarR": q["farR"]}  # fmt: skip
        for k in self.walls.ledger:
            Y.ext["d" + k] = led[k] + c * rates[k]
            Y.ext[k] = now.ext[k] + Y.ext["d" + k]
        return Y

    def state(self):
        """:meth:`Coupler.state` with each node's layer gathered by its coordinates."""
        st = super().state()
        lay = getattr(self.th, "layers", None)
        if lay is not None:
            for snap in (st.now, st.prev):
                lay.globalize(snap.ext)
            lay.globalize_plate(st.now.ext)
        return st

    def set_state(self, st) -> None:
        """:meth:`Coupler.set_state` from a state of :meth:`state` (any number of ranks)."""
        lay = getattr(self.th, "layers", None)
        if lay is not None:
            import copy

            for snap in (st.now, st.prev):
                snap.ext = copy.deepcopy(snap.ext)
                lay.localize(snap.ext)
            plate = {k: st.now.ext.pop(k) for k in ("shape", "active", "shape@x", "hx")
                     if k in st.now.ext}  # fmt: skip
        super().set_state(st)
        if lay is not None:
            lay.localize_plate(plate)
