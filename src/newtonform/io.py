"""Reading and writing newtonform's files.

* Formation files (YAML, schema in ``docs/formation-files.md``)::

      name: my-shape          # optional, default: the file's stem
      dim: 2                  # optional with points (their length), default 2 with distances
      points: [[0, 0], [6, 0], [3, 5.196152422706632]]   # or:
      distances: [[0, 6, 6], [6, 0, 6], [6, 6, 0]]
      edges: [[0, 1], [1, 2]] # optional, complete graph if omitted

* Initial-position CSV: header ``x1,x2[,x3...]``, one row per robot in index order;
  :func:`read_initial_state_csv` also takes a last column ``heading`` (radians, each
  unicycle's heading at step 0).
* Trajectory CSV: header ``step,robot,x1,x2[,...]``, one row per robot per
  recorded step; floats are written with ``repr`` so they read back exactly.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ._atomic import atomic_path
from .exceptions import InputError
from .formation import Formation

__all__ = [
    "read_formation_file",
    "read_positions_csv",
    "read_initial_state_csv",
    "write_positions_csv",
    "write_trajectory_csv",
    "read_trajectory_csv",
    "write_json",
]


def read_formation_file(path) -> Formation:
    """Read a formation from a YAML file (:meth:`newtonform.Formation.from_file`).

    Raises
    ------
    FormationError
        Naming the file and the key when the file is missing, not YAML, has an
        unknown key, has both or neither of ``points``/``distances``, or describes
        an invalid or unrealizable formation.
    """
    return Formation.from_file(path)


def _read_number_table(
    path: Path, where: str, last: str | None = None, n_robots: int | None = None, dim: int | None = None
) -> tuple[list[str], np.ndarray]:
    """The header and the finite numbers of a positions CSV; ``last`` may end the header.

    A file larger than its positions can need is refused before it is read: the
    input-file limit, or 100 bytes a cell when the formation needs more (a float is <= 24).
    """
    from ._yaml import MAX_YAML_BYTES

    limit = max(MAX_YAML_BYTES, 100 * ((n_robots or 0) + 1) * ((dim or 3) + 1))
    try:
        size = path.stat().st_size if path.is_file() else 0
    except OSError:
        size = 0
    if size > limit:
        raise InputError(f"{where} has {size:,} bytes, more than the {limit:,} its positions can need")
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if any(c.strip() for c in r)]
    except FileNotFoundError:
        raise InputError(f"{where} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {where}: {exc}") from None
    if not rows:
        raise InputError(f"{where} is empty; expected a header x1,x2[,...] and one row per robot")
    header = [h.strip() for h in rows[0]]
    coords = header[:-1] if last is not None and header and header[-1] == last else header
    want = [f"x{k + 1}" for k in range(len(coords))]
    if coords != want or len(coords) < 1:
        tail = f"[,{last}]" if last else ""
        raise InputError(
            f"{where}: header must be {','.join(want[: max(2, len(coords))])}{tail}; got {','.join(header)}"
        )
    out = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise InputError(f"{where}, line {r + 2}: {len(row)} values, expected {len(header)}")
        for c, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f"{where}, line {r + 2}: {cell.strip()!r} is not a number") from None
            if not np.isfinite(v):
                raise InputError(f"{where}, line {r + 2}: {cell.strip()!r} is not finite")
            out[r, c] = v
    return header, out


def _check_counts(where: str, n_coords: int, n_rows: int, n_robots, dim) -> None:
    if dim is not None and n_coords != dim:
        raise InputError(f"{where} has {n_coords} coordinate column(s); the formation is {dim}-D")
    if n_robots is not None and n_rows != n_robots:
        raise InputError(f"{where} has {n_rows} robot row(s); the formation has {n_robots} robots")


def read_positions_csv(path, *, n_robots: int | None = None, dim: int | None = None) -> np.ndarray:
    """Read positions ``(n_robots, dim)`` from a CSV with header ``x1,x2[,...]``.

    Raises
    ------
    InputError
        Naming the file and line: missing file, bad header, a non-number or
        non-finite cell, a wrong number of robots or coordinates.
    """
    path = Path(path)
    where = f"positions file {str(path)!r}"
    header, out = _read_number_table(path, where, n_robots=n_robots, dim=dim)
    _check_counts(where, len(header), out.shape[0], n_robots, dim)
    return out


def read_initial_state_csv(
    path, *, n_robots: int | None = None, dim: int | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Read initial positions and, optionally, headings from a CSV.

    The header is ``x1,x2[,x3...]`` (:func:`read_positions_csv`) or the same followed by
    ``heading``: each robot's heading at step 0 in radians, for unicycles.

    Returns
    -------
    positions : ndarray, shape (n_robots, dim)
    headings : ndarray, shape (n_robots,), or None
        None when the file has no ``heading`` column.

    Raises
    ------
    InputError
        As :func:`read_positions_csv`, naming the file and line.
    """
    path = Path(path)
    where = f"positions file {str(path)!r}"
    header, out = _read_number_table(path, where, last="heading", n_robots=n_robots, dim=dim)
    if header[-1] != "heading":
        _check_counts(where, len(header), out.shape[0], n_robots, dim)
        return out, None
    _check_counts(where, len(header) - 1, out.shape[0], n_robots, dim)
    return np.ascontiguousarray(out[:, :-1]), out[:, -1].copy()


def write_positions_csv(positions: np.ndarray, path) -> Path:
    """Write positions ``(n_robots, dim)`` as a CSV readable by :func:`read_positions_csv`.

    Written whole or not at all (:func:`newtonform._atomic.atomic_path`).
    """
    path = Path(path)
    with atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([f"x{k + 1}" for k in range(positions.shape[1])])
        w.writerows([[repr(float(v)) for v in row] for row in positions])
    return path


def write_trajectory_csv(steps: np.ndarray, positions: np.ndarray, path) -> Path:
    """Write ``positions`` ``(n_records, n_robots, dim)`` recorded at ``steps`` as CSV.

    Header ``step,robot,x1,...``; one row per robot per step; exact floats. Written
    whole or not at all (:func:`newtonform._atomic.atomic_path`).
    """
    path = Path(path)
    n_rec, n, dim = positions.shape
    with atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        fh.write(",".join(["step", "robot", *[f"x{k + 1}" for k in range(dim)]]) + "\n")
        for r in range(n_rec):
            s = int(steps[r])
            fh.writelines(
                f"{s},{i}," + ",".join(map(repr, positions[r, i].tolist())) + "\n" for i in range(n)
            )
    return path


def read_trajectory_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a trajectory CSV back: ``(steps (n_records,), positions (n_records, n_robots, dim))``."""
    path = Path(path)
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read trajectory file {str(path)!r}: {exc}") from None
    steps = data[:, 0].astype(np.int64)
    robots = data[:, 1].astype(np.int64)
    n = int(robots.max()) + 1
    uniq = np.unique(steps)
    return uniq, data[:, 2:].reshape(len(uniq), n, -1)


def write_json(obj: dict, path) -> Path:
    """Write a JSON file (indent 2, keys in insertion order); non-finite floats become null.

    Written whole or not at all (:func:`newtonform._atomic.atomic_path`).
    """
    path = Path(path)
    text = json.dumps(_finite(obj), indent=2, default=_jsonable, allow_nan=False)
    with atomic_path(path) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")
    return path


def _finite(v):
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    if isinstance(v, (float, np.floating)) and not np.isfinite(v):
        return None
    return v


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"not JSON serializable: {type(v).__name__}")
