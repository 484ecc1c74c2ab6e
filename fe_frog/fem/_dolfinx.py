"""Import DOLFINx the way the wheel needs: ``dolfinx_solver`` first.

Every finite-element module imports DOLFINx, PETSc and UFL from here, so the order
is right wherever a user starts.
"""

import dolfinx_solver  # noqa: F401  (must precede dolfinx and petsc4py)
from mpi4py import MPI
from petsc4py import PETSc

import dolfinx
import dolfinx.fem.petsc
import ufl
from dolfinx import fem, io, mesh

__all__ = ["MPI", "PETSc", "dolfinx", "fem", "io", "mesh", "ufl"]
