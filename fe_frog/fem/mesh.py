"""Meshes with boundary tags. The communicator is the first argument."""

from __future__ import annotations

import numpy as np

from fe_frog.fem._dolfinx import MPI, mesh

__all__ = ["LEFT", "RIGHT", "interval"]

#: Facet tags of the walls x = -1 and x = +1.
LEFT, RIGHT = 1, 2


def interval(comm: MPI.Comm, cells: int) -> tuple[mesh.Mesh, mesh.MeshTags]:
    """The non-dimensional plate x ∈ (-1, 1) with ``cells`` equal cells.

    Returns:
        The mesh and its facet tags (:data:`LEFT` at x = -1, :data:`RIGHT` at x = +1).
    """
    msh = mesh.create_interval(comm, cells, [-1.0, 1.0])
    tdim = msh.topology.dim
    msh.topology.create_connectivity(tdim - 1, tdim)
    left = mesh.locate_entities_boundary(msh, tdim - 1, lambda x: np.isclose(x[0], -1.0))
    right = mesh.locate_entities_boundary(msh, tdim - 1, lambda x: np.isclose(x[0], 1.0))
    idx = np.concatenate([left, right]).astype(np.int32)
    val = np.concatenate([np.full_like(left, LEFT), np.full_like(right, RIGHT)]).astype(np.int32)
    order = np.argsort(idx)
    tags = mesh.meshtags(msh, tdim - 1, idx[order], val[order])
    return msh, tags
