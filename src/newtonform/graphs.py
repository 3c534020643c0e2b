"""Named formation graphs: ``complete``, ``knn-K`` and ``henneberg`` (``--graph`` of the CLI).

:func:`with_graph` gives a formation the graph a name describes, built from its
template: the complete graph, each robot linked to its ``K`` nearest neighbours
(:func:`~newtonform.rigidity.knn_graph`, symmetrized: about ``K n / 2`` to ``K n``
edges), or a random minimally rigid graph by Henneberg moves
(:func:`~newtonform.rigidity.henneberg_graph`, ``2n - 3`` edges in 2-D). A formation of
more than ``DENSE_ADJACENCY_MAX`` robots given a sparse graph is rebuilt from its
template with ``distance_storage="template"``, so that it holds no ``(n, n)`` array
at all and the compiled engine runs on neighbour lists at O(edges) per step.
"""

from __future__ import annotations

import re

from .adjacency import DENSE_ADJACENCY_MAX
from .exceptions import InputError
from .formation import Formation

__all__ = ["GRAPH_NAMES", "graph_edges", "with_graph"]

#: The graph names :func:`with_graph` takes, as help texts show them.
GRAPH_NAMES = ("complete", "knn-<K>", "henneberg")


def graph_edges(formation: Formation, graph: str, *, seed: int = 0) -> list[tuple[int, int]] | None:
    """The edges of the graph named ``graph`` on ``formation``'s robots (None: complete).

    Parameters
    ----------
    formation : Formation
    graph : str
        ``"complete"``, ``"knn-K"`` (``1 <= K <= n_robots - 1``) or ``"henneberg"``.
    seed : int
        Seed of the Henneberg moves.

    Returns
    -------
    list of (int, int) or None
        Sorted pairs ``(i, j)``, ``i < j``.
    """
    if not isinstance(graph, str):
        raise InputError(f"graph must be one of {', '.join(GRAPH_NAMES)}; got {graph!r}")
    from . import rigidity

    if graph == "complete":
        return None
    if graph == "henneberg":
        return rigidity.henneberg_graph(formation.n_robots, formation.dim, rng=seed)
    m = re.fullmatch(r"knn-(\d+)", graph)
    if m:
        k = int(m.group(1))
        if not 1 <= k <= formation.n_robots - 1:
            raise InputError(
                f"graph {graph!r}: K must be in 1..{formation.n_robots - 1} (the number of other robots)"
            )
        return rigidity.knn_graph(formation.template, k)
    raise InputError(f"unknown graph {graph!r}: use one of {', '.join(GRAPH_NAMES)} (e.g. knn-6)")


def with_graph(formation: Formation, graph: str, *, seed: int = 0) -> Formation:
    """``formation`` with the graph named ``graph`` (see :func:`graph_edges`), named ``NAME+GRAPH``.

    Up to ``DENSE_ADJACENCY_MAX`` robots the formation keeps its distances (only the
    graph changes); above, a sparse graph comes with template storage of the
    distances (computed from the template, exact differences), so that the
    formation holds O(n_robots + edges) memory.
    """
    edges = graph_edges(formation, graph, seed=seed)
    name = f"{formation.name}+{graph}"
    if edges is None or formation.n_robots <= DENSE_ADJACENCY_MAX:
        return formation.with_edges(edges).with_name(name)
    f = Formation.from_points(formation.template, name=name, edges=edges, distance_storage="template")
    return f.with_robot_radius(formation.robot_radius)
