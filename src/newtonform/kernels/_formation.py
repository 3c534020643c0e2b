"""The arrays the kernels read from a :class:`~newtonform.formation.Formation`, cached."""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

__all__ = ["FormationArrays", "formation_arrays", "readonly"]


def readonly(a, dtype=np.float64) -> np.ndarray:
    """A read-only C-contiguous view (a copy only if needed) of ``a`` as ``dtype``.

    The kernels are compiled per argument type; read-only arrays are a type of
    their own, so every formation array is passed read-only to share one build.
    """
    arr = np.ascontiguousarray(a, dtype=dtype).view()
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class FormationArrays:
    """A formation as the kernels see it.

    Attributes
    ----------
    distances : ndarray, shape (n_robots, n_robots), or None
        Desired distances; None when they are computed from ``template``.
    template : tuple of dim arrays, shape (n_robots,), or None
        Template coordinates by axis, set when ``distances`` is None.
    adjacency : ndarray of bool, shape (n_robots, n_robots)
    n_robots, dim : int
    max_distance : float
        Largest desired distance.
    """

    distances: np.ndarray | None
    template: tuple | None
    adjacency: np.ndarray
    n_robots: int
    dim: int
    max_distance: float


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def formation_arrays(formation) -> FormationArrays:
    """The :class:`FormationArrays` of ``formation`` (computed once per formation)."""
    cached = _CACHE.get(formation)
    if cached is not None:
        return cached
    adjacency = readonly(formation.adjacency, dtype=np.bool_)
    if getattr(formation, "distance_storage", "matrix") == "template":
        tmpl = np.asarray(formation.template, dtype=np.float64)
        template = tuple(readonly(tmpl[:, k]) for k in range(tmpl.shape[1]))
        distances = None
        max_distance = float(formation.distances.max())
    else:
        distances = readonly(formation.distances)
        template = None
        max_distance = float(distances.max())
    arrays = FormationArrays(
        distances=distances,
        template=template,
        adjacency=adjacency,
        n_robots=formation.n_robots,
        dim=formation.dim,
        max_distance=max_distance,
    )
    _CACHE[formation] = arrays
    return arrays
