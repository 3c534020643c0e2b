"""The grid of a sweep: :class:`SweepSpec`, its cells and chunks, and their validation.

A sweep is a grid of *cells*. Its axes, crossed in this order (the last varies
fastest): formation, box, method, the options of the laws (``weighting``,
``gain``, ...), step size, then each other stage kind of the pipeline
(sensing, safety, vehicle, schedule, step_rule) followed by its options
(``noise_std``, ``delay_steps``, ..., ``update_prob``). Any stage choice and any
option of any registered stage (:func:`newtonform.pipeline.option_table`) can be
an axis: a list of values. An option axis is crossed only with the cells whose
stage takes the option (``weighting`` only with ``newton-pairwise``, ``gain`` only
with the baselines); the other cells leave it unset. Every cell runs the same
``trials`` random starts, split into chunks of ``chunk_size`` trials. Running a
sweep is :mod:`newtonform.sweep.run`.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._tolerances import DEFAULT_TOLERANCE
from .._validation import check_float, check_int
from ..exceptions import InputError
from ..formation import Formation
from ..laws import LAWS
from ..pipeline import option_table, registries
from ..scenario import SWEEP_FIELDS, as_sweep_keys, nearest_key
from ..shapes import get_formation, list_formations
from .store import chunk_file_name

__all__ = ["SweepSpec", "SweepCell", "SweepChunk", "SpecError", "cells_of", "grid_keys"]

_WHERE = "SweepSpec"


class SpecError(InputError):
    """An invalid :class:`SweepSpec` field; ``key`` names it.

    ``message`` is a text or the error it rewords (kept as ``detail``, so that the
    command line can name the flag from its parts).
    """

    def __init__(self, key: str, message):
        super().__init__(str(message))
        self.key = key
        self.detail = message if isinstance(message, InputError) else None


@dataclass(frozen=True)
class SweepSpec:
    """A sweep's grid, trials and seed; immutable and validated at construction.

    List fields accept one value or a sequence and are stored as tuples, in the
    given order (which fixes cell numbers and seeds); values must be distinct.

    Parameters
    ----------
    methods : sequence of str
        Registered method names (``newtonform.LAWS``).
    formations : sequence of str
        Built-in names (``paper-triangle``, ``polygon-8``), family patterns
        expanded with ``sizes`` (``polygon-N``, ``grid-RxC``) or formation files
        (``*.yaml``, ``docs/formation-files.md``; named by their ``name`` key, else
        the file's stem). A file is read when the spec is built; its geometry is
        recorded in the results directory, so an edited file cannot resume a sweep.
    sizes : sequence of int or str, default ()
        Sizes substituted into every family pattern of ``formations``:
        ``polygon-N`` with sizes (4, 6) gives ``polygon-4`` and ``polygon-6``;
        ``grid-RxC`` takes sizes like ``"2x3"``.
    step_sizes : sequence of float, default (0.01,)
        Initial ``lambda`` (eq. 15).
    boxes : sequence of float, default (10.0,)
        Box sizes ``L``: initial positions uniform in ``[0, L]^dim``.
    trials : int, default 100
        Random starts per cell.
    n_steps : int, default 3000
    tolerance : float, default 0.05
        Convergence tolerance on the max pair error.
    seed : int, default 0
        Master seed, ``>= 0``.
    chunk_size : int, default 500
        Trials per task and per results file.
    oscillation_window : int, default 100
        Final steps over which the ``oscillation`` and steady-state error metrics
        are measured (the whole run when it has fewer steps), and over which a
        run with noisy sensing must stay below tolerance to count as converged.
    initial_headings : sequence of float, default ()
        Each robot's heading at step 0 in radians, the same in every trial (unicycles
        only: the grid's ``vehicle`` must be ``unicycle``; every formation must have
        that many robots). Empty: the vehicle's ``initial_heading`` option or its random
        draw per trial.
    grid : mapping, default {}
        Further axes: stage choices (``step_rule: [fixed, adaptive]``,
        ``sensing``, ``safety``, ``vehicle``, ``schedule``) and options of any stage
        (``weighting: [error, sum]``, ``noise_std: [0, 0.05]``), each a value or a
        list. :meth:`from_dict` and YAML files take these keys at the top level.
    """

    methods: tuple[str, ...]
    formations: tuple[str, ...]
    sizes: tuple[str, ...] = ()
    step_sizes: tuple[float, ...] = (0.01,)
    boxes: tuple[float, ...] = (10.0,)
    trials: int = 100
    n_steps: int = 3000
    tolerance: float = DEFAULT_TOLERANCE
    seed: int = 0
    chunk_size: int = 500
    oscillation_window: int = 100
    initial_headings: tuple[float, ...] = ()
    grid: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        checks = {
            "methods": lambda v, k: _names(v, k, choices=LAWS),
            "formations": _names,
            "sizes": _sizes,
            "step_sizes": _positive_floats,
            "boxes": _positive_floats,
            "trials": lambda v, k: check_int(v, k, _WHERE, low=1),
            "n_steps": lambda v, k: check_int(v, k, _WHERE, low=1),
            "tolerance": lambda v, k: check_float(v, k, _WHERE, low=0.0, low_open=True),
            "seed": lambda v, k: check_int(v, k, _WHERE, low=0),
            "chunk_size": lambda v, k: check_int(v, k, _WHERE, low=1),
            "oscillation_window": lambda v, k: check_int(v, k, _WHERE, low=1),
            "initial_headings": _headings,
        }
        for key, check in checks.items():
            try:
                object.__setattr__(self, key, check(getattr(self, key), key))
            except SpecError:
                raise
            except InputError as exc:
                raise SpecError(key, exc) from None
        object.__setattr__(self, "grid", _check_grid(self.grid, self.methods))
        resolved = tuple(_resolve_formation(n) for n in _expand_formations(self.formations, self.sizes))
        _check_distinct_names([f.name for f in resolved])
        object.__setattr__(self, "_formations", resolved)
        self._check_headings()
        self._check_size()

    def _check_headings(self) -> None:
        """Per-robot headings need unicycles and formations of as many robots."""
        if not self.initial_headings:
            return
        vehicles = self.grid.get("vehicle", ("single-integrator",))
        if any(v != "unicycle" for v in vehicles):
            raise SpecError(
                "initial_headings",
                f"The 'initial_headings' parameter of {_WHERE} needs vehicle: unicycle; "
                f"the vehicles are {', '.join(vehicles)}",
            )
        if "initial_heading" in self.grid:
            raise SpecError(
                "initial_headings",
                f"{_WHERE}: give initial_headings (one per robot) or initial_heading (one for all), not both",
            )
        n = len(self.initial_headings)
        for f in self._formations:
            if f.n_robots != n:
                raise SpecError(
                    "initial_headings",
                    f"The 'initial_headings' parameter of {_WHERE} has {n} headings; "
                    f"formation {f.name!r} has {f.n_robots} robots",
                )

    def _check_size(self) -> None:
        """Refuse a sweep whose positions would overflow or whose chunk list would not fit in memory."""
        from .._memory import check_fits
        from .._tolerances import MAX_COORDINATE

        reach = max(self.boxes) + self.n_steps * max(self.step_sizes)
        if reach > MAX_COORDINATE:
            raise SpecError(
                "step_sizes",
                f"The 'step_sizes' parameter of {_WHERE} is too large: {max(self.step_sizes):g} x "
                f"{self.n_steps} steps from a box of {max(self.boxes):g} could carry robots to {reach:g}, "
                f"beyond the limit {MAX_COORDINATE:g} on coordinates (beyond it the laws overflow).",
            )
        n_chunks = len(self.cells()) * -(-self.trials // self.chunk_size)
        try:
            # each chunk is an object, a name in the manifest and in the store's bookkeeping
            check_fits(
                n_chunks * 1024.0,
                f"a sweep of {self.trials} trials per cell in {n_chunks} chunks of {self.chunk_size}",
                "use fewer trials or a larger chunk_size",
            )
        except InputError as exc:
            raise SpecError("trials", str(exc)) from None

    # -- construction from files ---------------------------------------------------
    @classmethod
    def from_dict(cls, data, *, source: str = _WHERE, base_dir=None) -> SweepSpec:
        """Build a spec from a mapping whose keys are the field names.

        The keys of a scenario (docs/scenarios.md) stand for the fields of the same
        meaning (``steps`` for ``n_steps``, ``method`` for ``methods``; see
        :func:`newtonform.scenario.as_sweep_keys`); relative files are relative to
        ``base_dir`` when given. Errors name ``source`` (a file name) and the offending key.
        """
        if not isinstance(data, dict):
            raise InputError(
                f"{source}: a sweep spec must be a mapping of field names to values; "
                f"got {type(data).__name__}"
            )
        data = as_sweep_keys(data, source=source, base_dir=base_dir)
        fields = [f.name for f in dataclasses.fields(cls) if f.name != "grid"]
        axes = grid_keys()
        unknown = [k for k in data if k not in fields and k not in axes]
        if unknown:
            near = nearest_key(unknown[0], [*fields, *axes, *SWEEP_FIELDS])
            raise InputError(
                f"{source}: unknown key {unknown[0]!r} (the nearest valid key is {near!r}); valid keys are "
                f"{', '.join(fields)} and the axes {', '.join(axes)}"
            )
        data = {
            **{k: v for k, v in data.items() if k in fields},
            "grid": {k: v for k, v in data.items() if k in axes},
        }
        data.setdefault("methods", [LAWS.default])  # as a scenario's method
        for key in ("formations",):
            if key not in data:
                raise InputError(f"{source}: missing key {key!r}")
        try:
            return cls(**data)
        except SpecError as exc:
            err = SpecError(exc.key, f"{source}: key {exc.key!r}: {exc}")
            err.detail = exc.detail
            raise err from None

    @classmethod
    def split(cls, data: dict) -> dict:
        """``data`` with the keys that are grid axes moved into ``grid`` (the constructor's form)."""
        fields = {f.name for f in dataclasses.fields(cls)} - {"grid"}
        grid = {**data.get("grid", {}), **{k: v for k, v in data.items() if k not in fields and k != "grid"}}
        return {**{k: v for k, v in data.items() if k in fields}, "grid": grid}

    @classmethod
    def from_yaml(cls, path) -> SweepSpec:
        """Read a spec from a YAML file whose keys are the field names (``docs/sweep.md``).

        Numbers written as YAML strings (PyYAML reads ``1e-2`` as a string) are
        accepted in the float fields.
        """
        from .._yaml import read_yaml_file

        path = Path(path)
        data = read_yaml_file(path, str(path))  # errors start with the file, as those of its keys
        if isinstance(data, dict):
            numeric = {name for name, (_, opt) in option_table().items() if opt.type in (float, int)}
            for key in ("step_sizes", "step_size", "boxes", "box", "tolerance", "initial_headings", *numeric):
                if key in data:
                    data[key] = _numeric_strings(data[key])
        return cls.from_dict(data, source=str(path), base_dir=path.parent)

    def to_dict(self) -> dict:
        """The fields as plain JSON-ready values (lists for tuples), the grid's axes at the top level."""
        out = {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self) if f.name != "grid"}
        out.update({k: _plain(v) for k, v in self.grid.items()})
        return out

    def replace(self, **changes) -> SweepSpec:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # -- the grid ------------------------------------------------------------------
    @property
    def formation_names(self) -> tuple[str, ...]:
        """The formations after expanding family patterns with ``sizes``, in seed order."""
        return tuple(f.name for f in self._formations)

    def formation_objects(self) -> tuple[Formation, ...]:
        """The :class:`Formation` of each of :attr:`formation_names`."""
        return self._formations

    def cells(self) -> tuple[SweepCell, ...]:
        """The grid's cells, numbered in axis order (see the module docstring)."""
        return tuple(cells_of(self.formation_names, self.boxes, self.methods, self.step_sizes, self.grid))

    def chunks(self) -> tuple[SweepChunk, ...]:
        """Every chunk: each cell's trials ``0 .. trials - 1`` in runs of ``chunk_size``."""
        return tuple(
            SweepChunk(cell.index, start, min(start + self.chunk_size, self.trials))
            for cell in self.cells()
            for start in range(0, self.trials, self.chunk_size)
        )

    @property
    def n_trials_total(self) -> int:
        """Trials in the whole sweep (cells x trials)."""
        return len(self.cells()) * self.trials


@dataclass(frozen=True)
class SweepCell:
    """One grid cell: the parameters shared by its trials.

    ``choices`` holds the cell's values of the grid's other axes (stage names and
    options): keywords of :func:`newtonform.simulate_batch`.
    """

    index: int
    formation_index: int
    formation: str
    box: float
    method: str
    step_size: float
    choices: tuple = ()

    @property
    def options(self) -> dict:
        """The stage choices and options of this cell, as keywords of ``simulate_batch``."""
        return dict(self.choices)

    def params(self, spec: SweepSpec) -> dict:
        """The grid parameters of this cell besides the pipeline's (:meth:`Pipeline.params`)."""
        return {
            "method": self.method,
            "formation": self.formation,
            "step_size": self.step_size,
            "box": self.box,
            "n_steps": spec.n_steps,
            "tolerance": spec.tolerance,
        }


@dataclass(frozen=True)
class SweepChunk:
    """Trials ``start .. stop - 1`` of cell ``cell``: one task and one results file."""

    cell: int
    start: int
    stop: int

    @property
    def name(self) -> str:
        return chunk_file_name(self.cell, self.start, self.stop)

    @property
    def n_trials(self) -> int:
        return self.stop - self.start


# -- validation helpers -------------------------------------------------------------
def grid_keys() -> list[str]:
    """The keys a sweep takes as further axes: stage choices, then every option."""
    from ..pipeline import STAGE_KEYWORDS

    return [k for k in STAGE_KEYWORDS.values() if k != "method"] + list(option_table())


def _axis_order(grid: dict) -> tuple[list[str], list[str]]:
    """Grid keys crossed before the step size (law options) and after it (the other kinds), in order."""
    from ..pipeline import STAGE_KEYWORDS

    table = option_table()
    law = [k for k in table if table[k][0] == "law" and k in grid]
    after = []
    for kind, keyword in STAGE_KEYWORDS.items():
        if kind == "law":
            continue
        if keyword in grid:
            after.append(keyword)
        after += [k for k in table if table[k][0] == kind and k in grid]
    return law, after


def _takes(kind: str, choice: str, option: str) -> bool:
    """Whether the stage ``choice`` of ``kind`` declares ``option``."""
    return any(o.name == option for o in registries()[kind][choice].options)


def cells_of(formations, boxes, methods, step_sizes, grid=None) -> list[SweepCell]:
    """The :class:`SweepCell` list of a grid, in cell order (the last axis fastest)."""
    from ..pipeline import STAGE_KEYWORDS

    grid = dict(grid or {})
    table = option_table()
    regs = registries()
    law_axes, after = _axis_order(grid)
    choice_keys = {v for k, v in STAGE_KEYWORDS.items() if k != "law"}

    def expand(axes, base: dict, method: str) -> list[dict]:
        out = [base]
        for key in axes:
            nxt = []
            for cell in out:
                if key in choice_keys:
                    nxt += [{**cell, key: v} for v in grid[key]]
                    continue
                kind = table[key][0]
                chosen = method if kind == "law" else cell.get(STAGE_KEYWORDS[kind], regs[kind].default)
                if _takes(kind, chosen, key):
                    nxt += [{**cell, key: v} for v in grid[key]]
                else:
                    nxt.append(cell)
            out = nxt
        return out

    cells = []
    for fi, name in enumerate(formations):
        for box in boxes:
            for method in methods:
                for law_part in expand(law_axes, {}, method):
                    for lam in step_sizes:
                        for rest in expand(after, law_part, method):
                            cells.append(
                                SweepCell(
                                    len(cells), fi, name, float(box), method, float(lam), tuple(rest.items())
                                )
                            )
    return cells


def _check_grid(grid, methods) -> dict:
    """The grid's axes as tuples of validated, distinct values; errors name the key."""
    from ..pipeline import STAGE_KEYWORDS

    if not isinstance(grid, dict):
        raise SpecError("grid", f"The 'grid' parameter of {_WHERE} must be a mapping of axes to values.")
    table = option_table()
    regs = registries()
    keyword_kind = {v: k for k, v in STAGE_KEYWORDS.items() if k != "law"}
    out = {}
    for key, value in grid.items():
        if key in keyword_kind:
            try:
                out[key] = _names(value, key, choices=regs[keyword_kind[key]])
            except InputError as exc:
                raise SpecError(key, exc) from None
        elif key in table:
            opt = table[key][1]
            try:
                items = [_numeric_strings(v) if opt.type is float else v for v in _items(value, key)]
                out[key] = _distinct([opt.check(v, _WHERE) for v in items], key)
            except InputError as exc:
                raise SpecError(key, exc) from None
        else:
            raise SpecError(key, f"{_WHERE} has no axis {key!r}; the axes are: {', '.join(grid_keys())}")
    for key in out:  # an option axis must apply to at least one cell
        if key in keyword_kind:
            continue
        kind = table[key][0]
        names = list(methods) if kind == "law" else list(out.get(STAGE_KEYWORDS[kind], (regs[kind].default,)))
        if not any(_takes(kind, n, key) for n in names):
            takers = [n for n in regs[kind].names() if _takes(kind, n, key)]
            raise SpecError(
                key,
                f"The '{key}' parameter of {_WHERE} applies to the {kind.replace('_', ' ')} stage(s) "
                f"{', '.join(takers)}, and none is in this sweep ({', '.join(names)}).",
            )
    # An axis of the default alone is the sweep without that axis (docs/sweep.md): dropped,
    # so that writing a default out (--weighting error) names the same sweep, and resumes it.
    for key in list(out):
        default = regs[keyword_kind[key]].default if key in keyword_kind else table[key][1].default
        if out[key] == (default,):
            del out[key]
    return out


def _items(value, key: str, *, allow_empty: bool = False) -> list:
    if isinstance(value, (str, bytes, int, float, bool, np.generic)):
        value = [value]
    try:
        items = list(value)
    except TypeError:
        raise InputError(
            f"The '{key}' parameter of {_WHERE} must be a value or a list of values. Got {value!r} instead."
        ) from None
    if not items and not allow_empty:
        raise InputError(f"The '{key}' parameter of {_WHERE} must list at least one value.")
    return items


def _distinct(items: list, key: str) -> tuple:
    seen = set()
    for v in items:
        if v in seen:
            raise InputError(f"The '{key}' parameter of {_WHERE} lists {v!r} twice.")
        seen.add(v)
    return tuple(items)


def _names(value, key: str, choices=None) -> tuple[str, ...]:
    items = _items(value, key)
    for v in items:
        if not isinstance(v, str) or not v.strip():
            raise InputError(f"The '{key}' parameter of {_WHERE} must list non-empty names. Got {v!r}.")
        if choices is not None and v not in choices:
            raise InputError(
                f"The '{key}' parameter of {_WHERE}: unknown value {v!r}; choose from "
                f"{', '.join(sorted(choices))}."
            )
    return _distinct([v.strip() for v in items], key)


def _sizes(value, key: str) -> tuple[str, ...]:
    out = []
    for v in _items(value, key, allow_empty=True):
        if isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) and v > 0:
            out.append(str(int(v)))
        elif isinstance(v, str) and re.fullmatch(r"[1-9]\d*(x[1-9]\d*)?", v.strip()):
            out.append(v.strip())
        else:
            raise InputError(
                f"The '{key}' parameter of {_WHERE} must list positive ints (or "
                f"'RxC' strings for grid-RxC). Got {v!r}."
            )
    return _distinct(out, key)


def _headings(value, key: str) -> tuple[float, ...]:
    if value is None or (isinstance(value, (list, tuple)) and not value):
        return ()
    return tuple(check_float(v, key, _WHERE) for v in _items(value, key))


def _positive_floats(value, key: str) -> tuple[float, ...]:
    items = [check_float(v, key, _WHERE, low=0.0, low_open=True) for v in _items(value, key)]
    return _distinct(items, key)


def _numeric_strings(value):
    def conv(v):
        if isinstance(v, str):
            try:
                return float(v)
            except ValueError:
                return v
        return v

    return [conv(v) for v in value] if isinstance(value, list) else conv(value)


def _plain(value):
    """JSON-ready: tuples as lists, infinity (an option's "no limit") as the text ``"inf"``.

    ``"inf"`` reads back as infinity (:func:`_numeric_strings`), so a spec survives
    its manifest and a YAML config written from it.
    """
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float) and value == float("inf"):
        return "inf"
    return value


def _families() -> dict[str, str]:
    """Family patterns (``polygon-N``) -> their placeholder (``N``)."""
    out = {}
    for e in list_formations():
        stem, _, last = e.pattern.rpartition("-")
        if stem and last in ("N", "RxC"):
            out[e.pattern] = last
    return out


def _expand_formations(formations, sizes) -> list[str]:
    families = _families()
    used = [f for f in formations if f in families]
    if sizes and not used:
        raise SpecError(
            "sizes",
            f"The 'sizes' parameter of {_WHERE} applies to family patterns "
            f"({', '.join(families)}), and none is among the formations.",
        )
    names = []
    for f in formations:
        if f in families:
            if not sizes:
                raise SpecError("sizes", f"The formation {f!r} is a family: give its sizes in 'sizes'.")
            names.extend(f[: -len(families[f])] + s for s in sizes)
        else:
            names.append(f)
    return names


def _check_distinct_names(names) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise SpecError(
                "formations",
                f"The 'formations' parameter of {_WHERE} gives the "
                f"formation {n!r} twice (after expanding sizes and file names).",
            )
        seen.add(n)


def _resolve_formation(name: str) -> Formation:
    try:
        if name.lower().endswith((".yaml", ".yml")):
            return Formation.from_file(name)  # named by its 'name' key, else the file's stem
        return get_formation(name)
    except InputError as exc:
        raise SpecError("formations", f"The 'formations' parameter of {_WHERE}: {exc}") from None
