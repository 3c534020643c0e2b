"""Built-in formations: the paper's two shapes and parametric families.

Every built-in is reachable by a name: a fixed name (``paper-triangle``) or a
family with parameters in the name (``polygon-8``, ``grid-3x4``). Names are
listed by :func:`list_formations` and resolved by :func:`get_formation`.

The paper's shapes (docs/paper-reading.md section 4):

``paper-triangle``
    Equilateral triangle of side 6 with six robots: robots 0-2 are the vertices
    (0, 0), (6, 0), (3, 3*sqrt(3)); robots 3-5 the midpoints of edges 0-1, 1-2
    and 2-0. Desired distances 3, 6 and 3*sqrt(3).
``paper-parallelogram``
    The 2 x 3 grid of spacing 3, robots in row-major order (0,0), (3,0), (6,0),
    (0,3), (3,3), (6,3). Desired distances 3, 6, 3*sqrt(2) and 3*sqrt(5).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .exceptions import FormationError
from .formation import Formation, check_formation_size, resolve_storage

__all__ = [
    "paper_triangle",
    "paper_parallelogram",
    "regular_polygon",
    "line",
    "grid",
    "tetrahedron",
    "octahedron",
    "cube",
    "helix",
    "get_formation",
    "list_formations",
    "FormationEntry",
]

SQ3 = float(np.sqrt(3.0))


def paper_triangle() -> Formation:
    """The paper's equilateral triangle, side 6, six robots (section III)."""
    v = np.array([[0.0, 0.0], [6.0, 0.0], [3.0, 3.0 * SQ3]])
    mids = np.array([(v[0] + v[1]) / 2, (v[1] + v[2]) / 2, (v[2] + v[0]) / 2])
    return Formation.from_points(np.vstack([v, mids]), name="paper-triangle")


def paper_parallelogram() -> Formation:
    """The paper's "parallelogram": a 2 x 3 grid of spacing 3 (section III)."""
    return grid(2, 3, spacing=3.0).with_name("paper-parallelogram")


def regular_polygon(
    n: int, *, side: float = 1.0, dim: int = 2, distance_storage: str = "matrix"
) -> Formation:
    """``n`` robots on the vertices of a regular polygon with edge length ``side``.

    Robot ``k`` is at angle ``2 pi k / n`` on the circumscribed circle; extra
    dimensions (``dim > 2``) are zero.
    """
    n = _need_int(n, "polygon size", 3)
    check_formation_size(n, max(dim, 2), f"polygon-{n}", distance_storage)
    r = side / (2 * np.sin(np.pi / n))
    ang = 2 * np.pi * np.arange(n) / n
    pts = np.zeros((n, max(dim, 2)))
    pts[:, 0], pts[:, 1] = r * np.cos(ang), r * np.sin(ang)
    return Formation.from_points(pts, name=f"polygon-{n}", distance_storage=distance_storage)


def line(n: int, *, spacing: float = 1.0, dim: int = 2, distance_storage: str = "matrix") -> Formation:
    """``n`` robots evenly spaced along the first axis."""
    n = _need_int(n, "line length", 2)
    check_formation_size(n, dim, f"line-{n}", distance_storage)
    pts = np.zeros((n, dim))
    pts[:, 0] = spacing * np.arange(n)
    return Formation.from_points(pts, name=f"line-{n}", distance_storage=distance_storage)


def grid(rows: int, cols: int, *, spacing: float = 1.0, distance_storage: str = "matrix") -> Formation:
    """``rows x cols`` robots on a square grid, row-major: robot ``r*cols + c`` at ``(c, r)*spacing``."""
    rows, cols = _need_int(rows, "grid rows", 1), _need_int(cols, "grid columns", 1)
    if rows * cols < 2:
        raise FormationError("a grid needs at least 2 robots")
    check_formation_size(rows * cols, 2, f"grid-{rows}x{cols}", distance_storage)
    r, c = np.divmod(np.arange(rows * cols), cols)
    pts = spacing * np.column_stack([c, r]).astype(float)
    return Formation.from_points(pts, name=f"grid-{rows}x{cols}", distance_storage=distance_storage)


def tetrahedron(*, side: float = 1.0) -> Formation:
    """Four robots on a regular tetrahedron with edge ``side`` (3-D)."""
    pts = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)
    return Formation.from_points(pts * side / (2 * np.sqrt(2)), name="tetrahedron")


def octahedron(*, side: float = 1.0) -> Formation:
    """Six robots on a regular octahedron with edge ``side`` (3-D)."""
    pts = np.vstack([np.eye(3), -np.eye(3)])
    return Formation.from_points(pts * side / np.sqrt(2), name="octahedron")


def cube(*, side: float = 1.0) -> Formation:
    """Eight robots on the corners of a cube with edge ``side`` (3-D)."""
    pts = np.array([[(k >> b) & 1 for b in range(3)] for k in range(8)], dtype=float)
    return Formation.from_points(pts * side, name="cube")


def helix(
    n: int, *, radius: float = 2.0, pitch: float = 1.0, turns: float = 1.0, distance_storage: str = "matrix"
) -> Formation:
    """``n`` robots on a helix around the third axis (3-D)."""
    n = _need_int(n, "helix size", 2)
    check_formation_size(n, 3, f"helix-{n}", distance_storage)
    t = np.linspace(0.0, 2 * np.pi * turns, n, endpoint=False)
    pts = np.column_stack([radius * np.cos(t), radius * np.sin(t), pitch * t / (2 * np.pi)])
    return Formation.from_points(pts, name=f"helix-{n}", distance_storage=distance_storage)


def _need_int(v, what: str, low: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise FormationError(f"{what} must be an int >= {low}; got {v!r}")
    return int(v)


@dataclass(frozen=True)
class FormationEntry:
    """A built-in formation name: ``pattern`` is shown to users, ``regex`` parses it."""

    pattern: str
    description: str
    regex: str
    build: Callable[..., Formation]


_ENTRIES = [
    FormationEntry(
        "paper-triangle",
        "paper's equilateral triangle, side 6, 6 robots (2-D)",
        r"paper-triangle",
        lambda: paper_triangle(),
    ),
    FormationEntry(
        "paper-parallelogram",
        "paper's 2x3 grid of spacing 3, 6 robots (2-D)",
        r"paper-parallelogram",
        lambda: paper_parallelogram(),
    ),
    FormationEntry(
        "polygon-N",
        "regular N-gon with unit edges (2-D), e.g. polygon-8",
        r"polygon-(\d+)",
        lambda n, **kw: regular_polygon(int(n), **kw),
    ),
    FormationEntry(
        "line-N",
        "N robots on a line, unit spacing (2-D), e.g. line-5",
        r"line-(\d+)",
        lambda n, **kw: line(int(n), **kw),
    ),
    FormationEntry(
        "grid-RxC",
        "R x C square grid, unit spacing (2-D), e.g. grid-3x4",
        r"grid-(\d+)x(\d+)",
        lambda r, c, **kw: grid(int(r), int(c), **kw),
    ),
    FormationEntry(
        "tetrahedron",
        "regular tetrahedron, unit edges, 4 robots (3-D)",
        r"tetrahedron",
        lambda: tetrahedron(),
    ),
    FormationEntry(
        "octahedron", "regular octahedron, unit edges, 6 robots (3-D)", r"octahedron", lambda: octahedron()
    ),
    FormationEntry("cube", "cube, unit edges, 8 robots (3-D)", r"cube", lambda: cube()),
    FormationEntry(
        "helix-N",
        "N robots on one turn of a helix, radius 2, pitch 1 (3-D)",
        r"helix-(\d+)",
        lambda n, **kw: helix(int(n), **kw),
    ),
]


#: The parametrized names as messages show them: placeholder, and what it accepts.
_PATTERN_TEXT = {
    "polygon-N": "polygon-<N> (N >= 3)",
    "line-N": "line-<N> (N >= 2)",
    "grid-RxC": "grid-<R>x<C> (R x C >= 2)",
    "helix-N": "helix-<N> (N >= 2)",
}
_EXAMPLES = {"polygon-N": "polygon-6", "line-N": "line-5", "grid-RxC": "grid-2x3", "helix-N": "helix-8"}


def list_formations() -> list[FormationEntry]:
    """The built-in formation names and what they are."""
    return list(_ENTRIES)


def get_formation(name: str, *, distance_storage: str = "matrix") -> Formation:
    """Build a built-in formation by name (see :func:`list_formations`).

    ``distance_storage`` (``"matrix"``, ``"template"`` or ``"auto"``, which is
    ``"template"``: every built-in is given by points) is how the formation holds its
    desired distances (:meth:`Formation.from_points`).

    Raises
    ------
    FormationError
        If ``name`` matches no built-in; the message lists the valid names.
    """
    for entry in _ENTRIES:
        m = re.fullmatch(entry.regex, str(name))
        if m:
            storage = resolve_storage(distance_storage)
            if m.groups():  # a family: built with the storage (no matrix when template)
                f = entry.build(*m.groups(), distance_storage=storage)
            else:
                f = entry.build()
                if storage != f.distance_storage:
                    f = Formation.from_points(f.template, name=f.name, distance_storage=storage)
            return f.with_name(str(name))
    valid = ", ".join(_PATTERN_TEXT.get(e.pattern, e.pattern) for e in _ENTRIES)
    hint = ""
    if str(name) in _PATTERN_TEXT:
        hint = (
            f" ({name} is a family: give a size, e.g. {_EXAMPLES[str(name)]}, or use it with 'sweep --sizes')"
        )
    raise FormationError(f"unknown formation {name!r}{hint}; built-ins are: {valid} (or a YAML file path)")
