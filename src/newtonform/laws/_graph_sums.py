"""Sums over each robot's neighbours that the laws need once, without ``(n, n)`` float arrays.

The gains of the baseline laws and the offsets of consensus depend on the graph
(the formation's adjacency) and on the desired distances or the template. They are
computed in blocks of rows, so a formation whose distances come from its template
(``distance_storage="template"``) never builds an ``(n_robots, n_robots)`` matrix of
floats, and the result does not depend on how the distances are stored.
"""

from __future__ import annotations

import weakref

import numpy as np

from ..adjacency import EdgeAdjacency

__all__ = ["ROW_BLOCK_BYTES", "row_blocks", "max_degree", "max_neighbour_distance", "consensus_offset"]

#: Bytes of float64 temporaries per block of rows (the block holds ``rows * n_robots`` numbers).
ROW_BLOCK_BYTES = 32 * 2**20


def row_blocks(n_robots: int, width: int | None = None):
    """``(start, stop)`` blocks of rows of an ``(n_robots, width)`` float64 array of ROW_BLOCK_BYTES each."""
    per = max(1, ROW_BLOCK_BYTES // (8 * max(width or n_robots, 1)))
    for start in range(0, n_robots, per):
        yield start, min(n_robots, start + per)


def max_degree(formation) -> int:
    """The largest number of neighbours of a robot in ``formation``'s graph."""
    if formation.is_complete:
        return formation.n_robots - 1
    return int(formation.adjacency.sum(axis=1).max())


def max_neighbour_distance(formation) -> float:
    """The largest desired distance ``d_ij`` over the controlled pairs (neighbours)."""
    d = formation.distances
    if formation.is_complete:
        return float(d.max())
    adj = formation.adjacency
    if isinstance(adj, EdgeAdjacency):  # an edge list: read the edges' distances only
        return float(formation.edge_distances().max())
    rows = getattr(d, "rows", None)
    best = 0.0
    for a, b in row_blocks(formation.n_robots):
        block = rows(a, b) if rows is not None else np.asarray(d[a:b])
        best = max(best, float(np.where(adj[a:b], block, 0.0).max()))
    return best


def consensus_offset(formation) -> np.ndarray:
    """``offset_i = sum_j a_ij (c_i - c_j)`` of the template ``c``, shape ``(n_robots, dim)``.

    Equal to ``L c`` with ``L`` the graph Laplacian, computed as ``deg_i c_i - sum_j a_ij c_j``
    with the neighbours' sum in index order (compiled), so a robot's offset depends only on
    its own row of the graph. Computed once per formation.
    """
    cached = _OFFSETS.get(formation)
    if cached is not None:
        return cached.copy()
    from .._points import neighbour_sums

    c = np.asarray(formation.template, dtype=float)
    adj = formation.adjacency
    deg = adj.sum(axis=1)
    if isinstance(adj, EdgeAdjacency):  # an edge list: the neighbours' sum in index order, O(edges)
        indptr, indices = adj.csr()
        out = deg[:, None] * c - np.add.reduceat(c[indices], indptr[:-1], axis=0)
    else:
        out = deg[:, None] * c - neighbour_sums(adj, c)
    _OFFSETS[formation] = out
    return out.copy()


_OFFSETS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
