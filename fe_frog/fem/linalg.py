"""Direct solvers and per-step-size operator caches for the constant FE operators."""

from __future__ import annotations

from fe_frog.core.operators import REDUNDANT_BELOW, OperatorCache
from fe_frog.fem._dolfinx import PETSc

__all__ = ["REDUNDANT_BELOW", "OperatorCache", "SolveError", "lu_solver"]


class SolveError(RuntimeError):
    """A linear solve did not converge; the message carries PETSc's reason."""


def lu_solver(A: PETSc.Mat, prefix: str, *, package: str | None = None) -> PETSc.KSP:
    """A KSP that applies a reused LU factorization of ``A``.

    Serially PETSc's own LU; in parallel a redundant LU for small systems
    (< :data:`REDUNDANT_BELOW` rows) and MUMPS otherwise. All give the same result to
    round-off. Options can be overridden at run time through the PETSc options database
    with ``prefix`` (e.g. ``-fe_frog_heat_pc_type``).
    """
    comm = A.getComm()
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    ksp.setType("preonly")
    pc = ksp.getPC()
    if comm.getSize() > 1 and package is None and A.getSize()[0] < REDUNDANT_BELOW:
        pc.setType("redundant")
        opts = PETSc.Options()
        for key, val in (("redundant_ksp_type", "preonly"), ("redundant_pc_type", "lu")):
            if not opts.hasName(prefix + key):  # the user's -prefix options win
                opts[prefix + key] = val
        ksp.setFromOptions()
        ksp.setUp()
        return ksp
    pc.setType("lu")
    pc.setFactorSolverType(package or ("mumps" if comm.getSize() > 1 else "petsc"))
    ksp.setFromOptions()
    ksp.setUp()
    return ksp


def check_solve(ksp: PETSc.KSP, what: str) -> None:
    """Raise :class:`SolveError` when the last solve of ``ksp`` failed."""
    reason = ksp.getConvergedReason()
    if reason < 0:
        raise SolveError(f"{what}: linear solve failed, PETSc KSPConvergedReason = {reason}")


