"""Linear solvers of the 2-D plate: a reused direct factorization, or CG with a preconditioner.

``kind`` is a scene value (``heat_solver``, ``elastic_solver``):

* ``"mumps"``: MUMPS Cholesky (both operators are symmetric positive definite once the
  zero-energy mode is pinned), factorized once per operator and reused for every solve.
  In parallel, operators with fewer than :data:`REDUNDANT_BELOW` rows are factorized
  redundantly (every rank factors the whole matrix, PCREDUNDANT): a distributed MUMPS
  solve of a small 2-D system costs more in messages than it saves in flops.
* ``"cg-gamg"``: conjugate gradients with PETSc's smoothed-aggregation AMG. For the
  elasticity operator the near-null space (the three in-plane rigid-body modes) is
  attached with ``MatSetNearNullSpace``; the exact null space (translation in z of a plate
  with free ends) with ``MatSetNullSpace``.
* ``"cg-jacobi"``: conjugate gradients with point Jacobi (the heat operator M + c Kt is
  well conditioned for the step sizes of the frog-slider, c Kt ≲ M/h²·c).

Every option can be overridden at run time through the PETSc options database with the
solver's prefix. Iterative solves stop at ``rtol`` on the unpreconditioned residual.
"""

from __future__ import annotations

from fe_frog.config.spec import PLATE3D_MUMPS_MAX_DOFS
from fe_frog.core.solver_costs import SolverChoice, choose
from fe_frog.fem._dolfinx import PETSc

__all__ = [
    "ITERATIVE", "KINDS", "REDUNDANT_BELOW", "elastic_solver_kind", "heat_solver_kind",
    "make_solver",
    "orthonormal_nullspace",
]  # fmt: skip

KINDS = ("mumps", "cg-gamg", "cg-jacobi")
ITERATIVE = ("cg-gamg", "cg-jacobi")
#: Below this many global rows a parallel direct solve is done redundantly.
REDUNDANT_BELOW = 50_000


def elastic_solver_kind(value: str, dofs: int, dim: int, ranks: int = 1,
                        one_operator_solves: int | None = None) -> SolverChoice:  # fmt: skip
    """The elasticity solver of the scene value ``elastic_solver`` for a mesh of ``dofs``.

    ``"auto"``: MUMPS in 2-D; in 3-D :func:`fe_frog.core.solver_costs.choose`, the measured
    costs of benchmarks/plate3d_solvers.py (docs/plate3d.md §7): MUMPS outright where its
    set-up is cheap, CG + GAMG where MUMPS is too large for the machine, and between them
    CG + GAMG that switches an operator (contact set) to MUMPS once it has served enough
    solves to pay for the factorization. ``one_operator_solves``: a bilateral run's fixed
    steps (its operator never changes). Any other value is kept as given.
    """
    if value != "auto":
        return SolverChoice(value, None, f"{value}: given")
    if dim == 2:
        return SolverChoice("mumps", None, "mumps: the 2-D operators factorize cheaply")
    return choose(dofs, ranks=ranks, mumps_max=PLATE3D_MUMPS_MAX_DOFS,
                  one_operator_solves=one_operator_solves)  # fmt: skip


def heat_solver_kind(value: str, dim: int) -> str:
    """The Heat2D ``solver`` of the scene value ``heat_solver``.

    ``"auto"``: MUMPS in 2-D (the results of before the rule); in 3-D it stays ``"auto"``,
    which Heat2D resolves per operator (per c and open set) with
    :func:`fe_frog.core.solver_costs.heat_choice`: CG + Jacobi where the operator's
    stiffness number is small, CG + GAMG above (benchmarks/plate3d_heat_solvers.py). Any
    other value is kept as given.
    """
    return "mumps" if value == "auto" and dim == 2 else value


def orthonormal_nullspace(vectors: list[PETSc.Vec]) -> PETSc.NullSpace:
    """A PETSc null space from ``vectors``, orthonormalized by modified Gram-Schmidt."""
    basis = []
    for v in vectors:
        w = v.copy()
        for b in basis:
            w.axpy(-w.dot(b), b)
        w.normalize()
        basis.append(w)
    return PETSc.NullSpace().create(vectors=basis, comm=vectors[0].getComm())


def make_solver(
    A: PETSc.Mat,
    prefix: str,
    kind: str,
    *,
    rtol: float = 1e-10,
    near_nullspace: PETSc.NullSpace | None = None,
) -> PETSc.KSP:
    """A KSP for the SPD operator ``A`` (set up: the factorization or AMG hierarchy is built).

    Args:
        A: the operator.
        prefix: PETSc options prefix.
        kind: one of :data:`KINDS`.
        rtol: relative tolerance of the iterative kinds.
        near_nullspace: rigid-body modes for GAMG (elasticity).
    """
    if kind not in KINDS:
        raise ValueError(f"unknown solver kind {kind!r}; use one of {KINDS}")
    ksp = PETSc.KSP().create(A.getComm())
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    pc = ksp.getPC()
    if kind == "mumps":
        ksp.setType("preonly")
        if A.getComm().getSize() > 1 and A.getSize()[0] < REDUNDANT_BELOW:
            pc.setType("redundant")
            opts = PETSc.Options()
            for key, val in (("redundant_ksp_type", "preonly"), ("redundant_pc_type", "cholesky"),
                             ("redundant_pc_factor_mat_solver_type", "mumps")):  # fmt: skip
                if not opts.hasName(prefix + key):  # the user's -prefix options win
                    opts[prefix + key] = val
        else:
            pc.setType("cholesky")
            pc.setFactorSolverType("mumps")
    else:
        ksp.setType("cg")
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        ksp.setTolerances(rtol=rtol, atol=0.0, max_it=5000)
        if kind == "cg-jacobi":
            pc.setType("jacobi")
        else:
            pc.setType("gamg")
            if near_nullspace is not None:
                A.setNearNullSpace(near_nullspace)
    ksp.setFromOptions()
    ksp.setUp()
    return ksp
