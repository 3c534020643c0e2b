"""Reading and writing newtonform's files.

* Formation files (YAML, schema in ``docs/formation-files.md``)::

      name: my-shape          # optional, default: the file's stem
      dim: 2                  # optional with points (their length), default 2 with distances
      points: [[0, 0], [6, 0], [3, 5.196152422706632]]   # or:
      distances: [[0, 6, 6], [6, 0, 6], [6, 6, 0]]
      edges: [[0, 1], [1, 2]] # optional, complete graph if omitted

* Initial-position CSV: header ``x1,x2[,x3...]``, one row per robot in index order.
* Trajectory CSV: header ``step,robot,x1,x2[,...]``, one row per robot per
  recorded step; floats are written with ``repr`` so they read back exactly.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from .exceptions import InputError
from .formation import Formation

__all__ = [
    "read_formation_file",
    "read_positions_csv",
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


def read_positions_csv(path, *, n_robots: int | None = None, dim: int | None = None) -> np.ndarray:
    """Read positions ``(n_robots, dim)`` from a CSV with header ``x1,x2[,...]``.

    Raises
    ------
    InputError
        Naming the file and line: missing file, bad header, a non-number or
        non-finite cell, a wrong number of robots or coordinates.
    """
    from ._yaml import MAX_YAML_BYTES

    path = Path(path)
    where = f"positions file {str(path)!r}"
    # the input-file limit, or 100 bytes a cell when the formation needs more (a float is <= 24)
    limit = max(MAX_YAML_BYTES, 100 * ((n_robots or 0) + 1) * (dim or 3))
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
    want = [f"x{k + 1}" for k in range(len(header))]
    if header != want or len(header) < 1:
        raise InputError(
            f"{where}: header must be {','.join(want[: max(2, len(header))])}; got {','.join(header)}"
        )
    if dim is not None and len(header) != dim:
        raise InputError(f"{where} has {len(header)} coordinate column(s); the formation is {dim}-D")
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
    if n_robots is not None and out.shape[0] != n_robots:
        raise InputError(f"{where} has {out.shape[0]} robot row(s); the formation has {n_robots} robots")
    return out


def write_positions_csv(positions: np.ndarray, path) -> Path:
    """Write positions ``(n_robots, dim)`` as a CSV readable by :func:`read_positions_csv`."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([f"x{k + 1}" for k in range(positions.shape[1])])
        w.writerows([[repr(float(v)) for v in row] for row in positions])
    return path


def write_trajectory_csv(steps: np.ndarray, positions: np.ndarray, path) -> Path:
    """Write ``positions`` ``(n_records, n_robots, dim)`` recorded at ``steps`` as CSV.

    Header ``step,robot,x1,...``; one row per robot per step; exact floats.
    """
    path = Path(path)
    n_rec, n, dim = positions.shape
    with path.open("w", newline="", encoding="utf-8") as fh:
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
    """Write a JSON file (indent 2, keys in insertion order); non-finite floats become null."""
    path = Path(path)
    text = json.dumps(_finite(obj), indent=2, default=_jsonable, allow_nan=False)
    path.write_text(text + "\n", encoding="utf-8")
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
