"""What the 3-D solvers cost, and the ``"auto"`` rules built on it.

The elasticity's rule (``elastic_solver``) is below; the heat's (``heat_solver``,
:func:`heat_choice`) is at the end of the module.

The elastic operator of the box changes only with the contact set. Each operator costs a
set-up (MUMPS: the factorization; CG + GAMG: the AMG hierarchy) and then a solve per use.
MUMPS has the dearer set-up and the cheaper solves, so which one is cheaper depends on how
many solves an operator serves, and a run does not know that in advance: a bilateral run
keeps one operator for its whole length, a unilateral one builds a new one whenever its
contact set changes (many in a transient, few once it settles).

The rule is the ski-rental one. Every operator starts on CG + GAMG; once it has served
:meth:`SolverCosts.switch_after` solves, K = S_M / (s_G − s_M), it is factorized with MUMPS.
By then its GAMG solves have cost S_M more than MUMPS's would have, so whatever the
operator's lifetime, the cost is at most twice the cheaper of the two fixed choices plus
one GAMG set-up (and never more than MUMPS-only's plus that much). Where MUMPS's set-up is
cheap the rule is not needed: if one set-up and solve of MUMPS costs at most
:data:`OUTRIGHT` times GAMG's, a set used once loses little, and MUMPS is taken outright.
Where MUMPS's memory would pass :data:`MEMORY_SHARE` of the machine, GAMG is kept. A run
that keeps one operator for its whole length (bilateral walls) with at least K fixed steps
takes MUMPS from the start: the rule would switch it anyway.

The costs are power laws through two sizes measured on a quiet 1-rank run
(``python benchmarks/plate3d_solvers.py --sizes 31 45 --solvers mumps cg-gamg --np 1
--textbook-size 0``, docs/plate3d.md §7): they set ratios, not seconds, and ratios move
much less between machines than times do. NumPy-free on purpose (``math`` only).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

__all__ = [
    "HEAT_JACOBI_SIGMA", "HEAT_MUMPS_BELOW", "MEASURED", "MEMORY_SHARE", "OUTRIGHT",
    "SolverChoice", "SolverCosts", "choose", "heat_choice", "heat_rule_why",
]  # fmt: skip

#: The quiet 1-rank measurements: elastic dofs -> (MUMPS set-up [s], MUMPS solve [s],
#: MUMPS peak RSS [GiB], GAMG set-up [s], GAMG solve [s]) (docs/plate3d.md §7).
MEASURED = {
    98_304: (23.5, 0.217, 1.41, 4.4, 1.237),
    292_008: (281.0, 1.035, 5.3, 18.5, 5.95),
}
#: MUMPS outright where (S_M + s_M) ≤ OUTRIGHT · (S_G + s_G): the ski-rental's own bound.
OUTRIGHT = 2.0
#: MUMPS only where its predicted memory (all ranks of a node) is at most this share of it.
MEMORY_SHARE = 0.5
#: 2 ranks' MUMPS memory against 1 rank's at the same size (6.5 against 5.3 GiB, §7).
RANKS_MEMORY = 1.23


def _power(n: float, i: int) -> float:
    (n0, a), (n1, b) = sorted(MEASURED.items())
    q = math.log(b[i] / a[i]) / math.log(n1 / n0)
    return a[i] * (n / n0) ** q


@dataclass(frozen=True)
class SolverCosts:
    """The power-law costs at ``dofs`` elastic dofs (extrapolated outside 1e5-3e5)."""

    dofs: int

    mumps_setup = property(lambda self: _power(self.dofs, 0), doc="MUMPS set-up [s]")
    mumps_solve = property(lambda self: _power(self.dofs, 1), doc="MUMPS solve [s]")
    mumps_gib = property(lambda self: _power(self.dofs, 2), doc="MUMPS peak RSS [GiB]")
    gamg_setup = property(lambda self: _power(self.dofs, 3), doc="GAMG set-up [s]")
    gamg_solve = property(lambda self: _power(self.dofs, 4), doc="GAMG solve [s]")

    def switch_after(self) -> int:
        """K = S_M / (s_G − s_M): the GAMG solves after which MUMPS would have paid off."""
        gain = self.gamg_solve - self.mumps_solve
        if gain <= 0.0:  # not at any measured size; then MUMPS never pays
            return 2**62
        return max(1, math.ceil(self.mumps_setup / gain))

    def outright(self) -> bool:
        """MUMPS's set-up and one solve at most :data:`OUTRIGHT` × GAMG's."""
        return self.mumps_setup + self.mumps_solve <= OUTRIGHT * (self.gamg_setup + self.gamg_solve)

    def cost(self, kind: str, uses: list[int]) -> float:
        """Predicted seconds of operators used ``uses[i]`` times each.

        ``kind``: a fixed solver (``"mumps"``, ``"cg-gamg"``) or the rule (``"auto"``).
        """
        if kind == "mumps":
            return sum(self.mumps_setup + u * self.mumps_solve for u in uses)
        if kind == "cg-gamg":
            return sum(self.gamg_setup + u * self.gamg_solve for u in uses)
        k = self.switch_after()
        total = 0.0
        for u in uses:
            total += self.gamg_setup + min(u, k) * self.gamg_solve
            if u > k:
                total += self.mumps_setup + (u - k) * self.mumps_solve
        return total


@dataclass(frozen=True)
class SolverChoice:
    """What the rule chose.

    ``kind``: the solver an operator starts on; ``switch_after``: None, or the number of its
    solves after which it is factorized with MUMPS; ``why``: one line.
    """

    kind: str
    switch_after: int | None
    why: str


def machine_gib() -> float:
    """This machine's physical memory [GiB] (0 when the OS does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError, AttributeError):
        return 0.0


def choose(dofs: int, *, ranks: int = 1, mumps_max: int, memory_gib: float | None = None,
           one_operator_solves: int | None = None) -> SolverChoice:  # fmt: skip
    """The ``auto`` rule for a 3-D box of ``dofs`` elastic dofs (see the module docstring).

    Args:
        dofs: global elastic dofs.
        ranks: MPI ranks (for MUMPS's memory).
        mumps_max: the largest mesh the direct solver may take at all.
        memory_gib: the machine's memory (default: :func:`machine_gib`).
        one_operator_solves: for a run known to keep one operator (bilateral walls), a
            lower bound of its solves (its fixed steps): when it reaches K, MUMPS is taken
            outright, since the rule would switch anyway.
    """
    c = SolverCosts(int(dofs))
    mem = machine_gib() if memory_gib is None else float(memory_gib)
    need = c.mumps_gib * (RANKS_MEMORY if ranks > 1 else 1.0)
    if dofs > mumps_max:
        why = f"cg-gamg: {dofs:,} elastic dofs > the direct solver's limit {mumps_max:,}"
        return SolverChoice("cg-gamg", None, why)
    if mem > 0.0 and need > MEMORY_SHARE * mem:
        why = (f"cg-gamg: MUMPS would need about {need:.1f} GiB, more than "
               f"{MEMORY_SHARE:g} of this machine's {mem:.1f} GiB")  # fmt: skip
        return SolverChoice("cg-gamg", None, why)
    if c.outright():
        why = f"mumps: its set-up is cheap at this size (predicted {c.mumps_setup:.2g} s)"
        return SolverChoice("mumps", None, why)
    k = c.switch_after()
    if one_operator_solves is not None and one_operator_solves >= k:
        why = (f"mumps: one operator for at least {one_operator_solves} solves (bilateral, "
               f"fixed steps), more than the {k} that pay for its factorization")  # fmt: skip
        return SolverChoice("mumps", None, why)
    return SolverChoice(
        "cg-gamg", k,
        f"cg-gamg, then mumps for an operator (contact set) after {k} solves on it "
        f"(predicted set-up {c.mumps_setup:.3g} s against {c.gamg_setup:.3g} s, a solve "
        f"{c.mumps_solve:.3g} s against {c.gamg_solve:.3g} s)",
    )  # fmt: skip


# ---------------------------------------------------------------------------- heat (3-D)
#: ``heat_solver = "auto"`` in 3-D, per operator A = M + c Kt (one per c and open set): CG +
#: point Jacobi where its stiffness number σ = c max_i (Kt_ii / m_i) is at most
#: HEAT_JACOBI_SIGMA[0] · (heat dofs / 1e5) ** HEAT_JACOBI_SIGMA[1], CG + GAMG above
#: (benchmarks/plate3d_heat_solvers.py, docs/plate3d.md §7). Jacobi needs no set-up and
#: O(sqrt σ) iterations (bounded by Kt's own conditioning as c grows), GAMG a hierarchy and
#: about 10 iterations at every c. MUMPS's solve is the fastest only at the largest c
#: measured (0.146: by 0-25 % against GAMG's, 1 rank), where its factorization (10-100 ×
#: GAMG's set-up) pays after 200-900 solves on one operator; adaptive steps change c every
#: dozen steps or so (a case-4 run: 49 values of c in 602 steps), so GAMG is taken.
#: The threshold is where the Jacobi and GAMG solves cost the same, log-log interpolated in
#: σ at each size: σ* = 58 at 9.7e4 and 28 at 2.05e5 heat dofs (1 rank; the power law
#: through them).
HEAT_JACOBI_SIGMA = (56.0, -0.98)
#: Below this many heat dofs "auto" keeps MUMPS: its factorization takes under a second
#: there (0.3 s at 1.1e4, 1.9 s at 3.3e4 heat dofs), and an exact solve keeps the plate's
#: round-off identities (the box against the 1-D model to 1e-11: docs/plate3d.md §3-4)
#: where the tests check them; CG agrees to ksp_rtol only.
HEAT_MUMPS_BELOW = 20_000


def heat_rule_why() -> str:
    """The 3-D heat rule in one line (describe())."""
    s0, p = HEAT_JACOBI_SIGMA
    return (f"mumps below {HEAT_MUMPS_BELOW:,} heat dofs; above, per operator (c, open set): "
            f"cg-jacobi where sigma = c max(Kt_ii/m_i) <= {s0:g} (heat dofs / 1e5)^{p:g}, "
            f"cg-gamg above (benchmarks/plate3d_heat_solvers.py, docs/plate3d.md §7)")  # fmt: skip


def heat_choice(sigma: float, heat_dofs: int) -> SolverChoice:
    """The 3-D heat solver of one operator of stiffness number ``sigma`` (see above)."""
    if heat_dofs < HEAT_MUMPS_BELOW:
        return SolverChoice("mumps", None, f"mumps: {heat_dofs:,} heat dofs, a cheap factorization")
    s0, p = HEAT_JACOBI_SIGMA
    limit = s0 * (heat_dofs / 1e5) ** p
    if sigma <= limit:
        return SolverChoice("cg-jacobi", None, f"cg-jacobi: sigma {sigma:.3g} <= {limit:.3g}")
    return SolverChoice("cg-gamg", None, f"cg-gamg: sigma {sigma:.3g} > {limit:.3g}")
