"""The stage with walls that differ between the two faces (scene key ``wall_right``).

With one wall model at both faces the stage's extra wall flux is one number G, the same at
x = ±1, and the wall correction collapses onto the cached unit response of both faces
(:meth:`fe_frog.engine.stages.Stages._walls_stage`). With a wall model per face each face
has its own extra flux G_i (i = L, R, the flux beyond the operator's Bo (h_T − θ_i)) and
the stage is

    Θ = Θ_hom + G_L Θ_L + G_R Θ_R,   (M + c Kt) Θ_i = c b_i,   Θ_L = Θ_unit − Θ_R,

two rank-1 updates of the cached factorization (one extra solve per c, for Θ_R; the
backend's ``unit_right``). Each face's wall gives the plate the flux φ_i = α_i + β_i g −
κ_i θ_i (:meth:`fe_frog.physics.walls.Walls.face`, its own exchange h_i, partition η_i and
layer), so G_i = (α_i − Bo h_T) + β_i g + (Bo − κ_i) θ_i with θ = A + B G (A: Θ_hom's wall
values, B: the 2 × 2 wall values of Θ_L, Θ_R): a 2 × 2 linear system, solved in closed
form, makes G affine in the frictional flux g, G = G0 + g G1, and p = (P_hom + G0 · P_u) +
g (G1 · P_u). The body's scalar Newton closes the stage as always; an exchange h(p) or
h(gap) of either wall is iterated jointly on that one scalar (both faces see the same p
and the same gap) by the coupler's secant, to round-off. No DOLFINx here.
"""

from __future__ import annotations

from fe_frog.engine.state import Snapshot

__all__ = ["faces_stage"]


def _layer_stage(cp, w, key: str, rl, spec, stages, c: float, t: float, Y, hT: float):
    """The layer's stage without contact flux (S, U, its unit response); a sink: (h_T, 0)."""
    lay = w.layer
    if lay is None:
        return hT, 0.0, None
    rl[...] = 0.0
    for name, a in spec.sources:
        rl += a * cp._source(name, stages).ext[key]
    lay.stage_hom(c, rl, w.theta_far(t), Y.ext[key])
    lu = lay.unit(c)
    return float(Y.ext[key][0]), float(lu[0]), lu


def faces_stage(cp, i, spec, Y, c, t, hT, hF, z_r, zd_r, dW_r, dQ_r, P_hom, wall_hom, unit,
                P_unit, wall_unit, stages, mode, keep, h=None) -> Snapshot:  # fmt: skip
    """Steps 2-4 of a stage of coupler ``cp`` with a wall model per face (see the module).

    ``h``: the exponential heat step's length (schemes etd1/etd2, diagonal models), whose
    right-face response is the backend's ``unit_right_exp``.
    """
    wl = cp.walls
    wr = wl.right
    th = cp.th
    now = cp.now
    gap = cp.contact_open
    Bo = cp.Bi
    if spec.exp:
        uR, PuR, bRR = th.unit_right_exp(h, order=spec.exp, keep=keep)
    else:
        uR, PuR, bRR = th.unit_right(c, keep=keep)
    PuL = P_unit - PuR
    bLR = th.wall_sum(uR) - bRR  # θ_R(−1)
    uwR = th.wall_right(unit)
    bRL = uwR - bRR  # θ_L(+1)
    bLL = (wall_unit - uwR) - bLR  # θ_L(−1)
    AR = th.wall_right(Y.theta)
    AL = wall_hom - AR
    SL, UL, luL = _layer_stage(cp, wl, "layer", cp._rl[i], spec, stages, c, t, Y, hT)
    SR, UR, luR = _layer_stage(cp, wr, "layer_R", cp._rlR[i], spec, stages, c, t, Y, hT)
    led = cp._ledger_sources(spec, stages, now, wl.ledger)
    prior = stages[i - 1] if i > 0 else now

    def affine(x):
        aL, beL, kL = wl.face(wl.exchange(gap, x), SL, UL, open_=gap)
        aR, beR, kR = wr.face(wr.exchange(gap, x), SR, UR, open_=gap)
        dL, dR = Bo - kL, Bo - kR
        m11, m12 = 1.0 - dL * bLL, -dL * bLR
        m21, m22 = -dR * bRL, 1.0 - dR * bRR
        det = m11 * m22 - m12 * m21
        r0L, r0R = aL - Bo * hT + dL * AL, aR - Bo * hT + dR * AR
        G0L, G0R = (r0L * m22 - m12 * r0R) / det, (m11 * r0R - m21 * r0L) / det
        G1L, G1R = (beL * m22 - m12 * beR) / det, (m11 * beR - m21 * beL) / det
        return (G0L, G0R, G1L, G1R), P_hom + G0L * PuL + G0R * PuR, G1L * PuL + G1R * PuR

    if gap:
        w = cp.velocity_drive(t) if cp.velocity_drive is not None else (
            zd_r + c * cp.eps1 * cp.m0 * hF)  # fmt: skip

        def phase(x):
            coef, Ph, _ = affine(x)
            return -Ph, (w, 0.0, 0.0, 0.0, 1.0, coef)

        x0 = max(-prior.reaction, 0.0)
    else:

        def phase(x):
            coef, Ph, Pu = affine(x)
            return cp._contact_phase(t, mode, zd_r, c, hF, Ph, Pu, prior.zd, coef)

        x0 = max(prior.p, 0.0)
    varies = wl.varies(gap) or wr.varies(gap)
    w, P, g, F, dG, coef = cp._exchange_solve(phase, x0, varies)
    G0L, G0R, G1L, G1R = coef
    GL, GR = G0L + G1L * g, G0R + G1R * g
    th.axpy(Y.theta, GL, unit)  # G_L Θ_L + G_R Θ_R = G_L Θ_unit + (G_R − G_L) Θ_R
    th.axpy(Y.theta, GR - GL, uR)
    thL = AL + bLL * GL + bLR * GR
    thR = AR + bRL * GL + bRR * GR
    # the flux into each wall at its face: what the friction gives minus what the plate takes
    phiL = g - (GL + Bo * (hT - thL))
    phiR = g - (GR + Bo * (hT - thR))
    farL = farR = 0.0
    if luL is not None:
        Y.ext["layer"] += phiL * luL
        farL = wl.layer.far_flux(c, cp._rl[i], Y.ext["layer"])
    if luR is not None:
        Y.ext["layer_R"] += phiR * luR
        farR = wr.layer.far_flux(c, cp._rlR[i], Y.ext["layer_R"])
    share = 0.0 if gap else wl.share(g) + wr.share(g)
    Y.zd = w
    Y.z = z_r + c * w
    Y.wall = thL + thR
    Y.dW = dW_r + c * share
    Y.dQ = dQ_r + c * Bo * (2.0 * hT - Y.wall) + c * ((GL + GR) - share)
    Y.W, Y.Wc = now.W + Y.dW, 0.0
    Y.Q, Y.Qc = now.Q + Y.dQ, 0.0
    Y.p, Y.g, Y.F, Y.hF, Y.dG, Y.hT = P, g, F, hF, dG, hT
    Y.reaction = P if not gap else P_hom + GL * PuL + GR * PuR
    incs = (("Fric", 2.0 * g), ("Win", phiL + phiR), ("Far", farL + farR),
            ("WinR", phiR), ("FarR", farR))  # fmt: skip
    for k, inc in incs:
        Y.ext["d" + k] = led[k] + c * inc
        Y.ext[k] = now.ext[k] + Y.ext["d" + k]
    return Y
