"""One run in one YAML file: the scenario's keys, loading, checking, running and writing it.

A *scenario* says everything about a simulation: the formation (a built-in name, a
formation file or the formation inline), its graph, the initial positions (a CSV
file, the positions inline, or a box of random starts), the number of steps, the
seed, the step size and rule, the tolerance, and every stage of the step pipeline
with its options (the world and the reference path as files or inline). Its keys
are the names of ``newtonform simulate``'s flags with underscores (``--noise-std``
is ``noise_std``): the run's own keys (:func:`run_options`), the stage choices and
every option of every registered stage (:func:`newtonform.pipeline.option_table`),
so a newly declared option is a scenario key by being declared.

:func:`load_scenario` reads a file (paths in it are relative to its folder);
:meth:`Scenario.simulate` runs it; :meth:`Scenario.to_dict` is the *resolved*
scenario (every value filled in, files read and inlined) that ``newtonform
simulate`` writes to each run directory as ``scenario.yaml`` and that runs the same
simulation again, bit for bit. The keys are listed in docs/scenarios.md, which
:mod:`newtonform.scenario_schema` writes from these declarations.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from ._tolerances import DEFAULT_TOLERANCE
from .exceptions import InputError
from .options import STAGE_KINDS, Option, parse_option_text

__all__ = [
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "scenario_keys",
    "run_options",
    "nearest_key",
    "default_record_every",
    "RECORD_BUDGET",
    "SCENARIO_FILE",
    "FLAGS",
    "SWEEP_FIELDS",
    "SWEEP_ONLY_KEYS",
    "SIMULATE_ONLY_KEYS",
    "INLINE_KEYS",
    "FILE_KEYS",
    "as_sweep_keys",
]

#: The resolved scenario's file name in a run directory.
SCENARIO_FILE = "scenario.yaml"

#: Robot-steps recorded by default: a longer run records every ``ceil(steps x robots / budget)``
#: steps (``record_every``), so a 20,000-robot run does not store every step.
RECORD_BUDGET = 2_000_000

#: The source of values given as command-line flags: errors then name the flag.
FLAGS = "<command line>"

#: Scenario key -> the SweepSpec field of the same meaning (a sweep takes either spelling).
SWEEP_FIELDS = {
    "formation": "formations",
    "method": "methods",
    "step_size": "step_sizes",
    "box": "boxes",
    "steps": "n_steps",
    "window": "oscillation_window",
}

#: Keys of a sweep with no meaning for one run.
SWEEP_ONLY_KEYS = ("trials", "chunk_size", "sizes")

#: Scenario keys a sweep does not take (it draws every trial's start from box and seed).
SIMULATE_ONLY_KEYS = ("distance_storage", "graph", "init", "record_every")

#: Keys whose value may be given inline, and what the inline value is.
INLINE_KEYS = {
    "formation": "the keys of a formation file (docs/formation-files.md)",
    "init": "a list of rows, one [x1, x2, ...] per robot in index order, optionally ending in the "
    "robot's heading in radians (unicycles)",
    "world": "the keys of a world file (dim, obstacles; docs/safety.md)",
    "path": "the keys of a path file (dim, waypoints; docs/safety.md)",
}

#: Keys whose text value is a file, relative to the scenario file's folder
#: (``formation`` when it ends in .yaml/.yml or names an existing file).
FILE_KEYS = ("formation", "init", "world", "path")


def default_record_every(n_steps: int, n_robots: int) -> int:
    """``record_every``'s default: the smallest K >= 1 with ``(n_steps / K) n_robots <= RECORD_BUDGET``."""
    return max(1, -(-n_steps * n_robots // RECORD_BUDGET))


def run_options() -> tuple[Option, ...]:
    """The keys of a run besides the pipeline's stages, declared as :class:`~newtonform.options.Option`.

    Each is a flag of ``newtonform simulate`` (``step_size`` is ``--step-size``).
    """
    from .formation import STORAGE_CHOICES
    from .simulation import DEFAULT_WINDOW

    return (
        Option(
            "formation",
            str,
            None,
            "the formation: a built-in name ('newtonform formations'), a formation file, or inline",
        ),
        Option(
            "distance_storage",
            str,
            "auto",
            "how the formation holds its desired distances: an N x N matrix, or its template only "
            "(auto: template for formations given by points, matrix for those given by distances)",
            choices=STORAGE_CHOICES,
        ),
        Option(
            "graph",
            str,
            None,
            "replace the formation's graph: complete, knn-K or henneberg (seeded by seed)",
        ),
        Option(
            "init",
            str,
            None,
            "initial positions: a CSV file (header x1,x2[,...], one row per robot) or inline; instead of box",
        ),
        Option(
            "box",
            float,
            10.0,
            "random starts uniform in [0, box]^dim, outside the world's obstacles and twice the "
            "robot radius apart; instead of init",
            low=0.0,
            low_open=True,
        ),
        Option(
            "seed",
            int,
            0,
            "seed of the random start and of the random conditions (noise, lost messages, "
            "asynchrony, headings)",
            low=0,
        ),
        Option("steps", int, 1400, "number of steps", low=0),
        Option("step_size", float, 0.01, "step size lambda", low=0.0, low_open=True),
        Option(
            "tolerance",
            float,
            DEFAULT_TOLERANCE,
            "convergence tolerance on the max pair error",
            low=0.0,
            low_open=True,
        ),
        Option("window", int, DEFAULT_WINDOW, "final steps of the steady-state error", low=1),
        Option(
            "record_every",
            int,
            None,
            f"record the positions every K steps and the last (default: 1, or every "
            f"ceil(steps x robots / {RECORD_BUDGET:,}) steps above {RECORD_BUDGET:,} robot-steps)",
            low=1,
        ),
    )


@dataclass(frozen=True)
class _Key:
    option: Option
    group: str  # "run", or the stage kind of a stage choice or option
    is_choice: bool = False


def scenario_keys() -> dict[str, _Key]:
    """Every scenario key -> its declaration, in the order of the docs and of a resolved file.

    The run's keys (:func:`run_options`), then for each stage kind (in step order)
    its choice (``method`` for the law) and the options of its registered stages.
    """
    from .pipeline import STAGE_KEYWORDS, option_table, registries

    out = {o.name: _Key(o, "run") for o in run_options()}
    regs = registries()
    table = option_table()
    for kind in STAGE_KINDS:
        reg = regs[kind]
        keyword = STAGE_KEYWORDS[kind]
        out[keyword] = _Key(
            Option(keyword, str, reg.default, f"the {reg.label} stage", choices=tuple(reg.names())),
            kind,
            is_choice=True,
        )
        for name, (k, opt) in table.items():
            if k == kind:
                out[name] = _Key(opt, kind)
    return out


def nearest_key(key: str, valid) -> str:
    """The valid key closest to ``key`` (difflib's ratio), for "did you mean" messages."""
    valid = list(valid)
    return (difflib.get_close_matches(str(key), valid, n=1, cutoff=0.0) or valid[:1])[0]


class ScenarioError(InputError):
    """A bad scenario value; ``key`` names the key (``detail`` is the message without its place)."""

    def __init__(self, key: str, message: str, detail: str = ""):
        super().__init__(message)
        self.key = key
        self.detail = detail or message


def _place(source: str, key: str) -> str:
    if source == FLAGS:
        return "--" + key.replace("_", "-")
    return f"{source}, key {key!r}"


def _error(source: str, key: str, detail: str) -> ScenarioError:
    sep = " " if source == FLAGS and detail.startswith("must") else ": "  # "--steps must be ..."
    return ScenarioError(key, f"{_place(source, key)}{sep}{detail}", detail)


def _same_type(exc: InputError, message: str) -> InputError:
    """An error of ``exc``'s class (FormationError, ...) with ``message``."""
    try:
        return type(exc)(message)
    except TypeError:  # a subclass with another signature
        return InputError(message)


def _is_number(text: str) -> bool:
    """Whether ``text`` reads as a float (YAML 1.1 reads ``1e1`` as a string)."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def _is_file(text: str, base: Path | None) -> bool:
    p = Path(text)
    return p.suffix.lower() in (".yaml", ".yml") or ((base or Path()) / p).exists()


def _relative(text: str, base: Path | None) -> str:
    p = Path(text).expanduser()
    return str(p if base is None or p.is_absolute() else base / p)


def _check_rows(value, source: str, key: str) -> list:
    """Inline positions: a non-empty list of equally long lists of finite numbers."""
    import math

    if not value or not all(isinstance(r, list) and r for r in value):
        raise _error(source, key, "inline positions must be a list of [x1, x2, ...] rows, one per robot")
    if len({len(r) for r in value}) > 1:
        raise _error(source, key, f"the rows have different lengths {sorted({len(r) for r in value})}")
    out = []
    for i, row in enumerate(value):
        vals = []
        for c, v in enumerate(row):
            if isinstance(v, str):
                try:
                    v = float(v.strip())
                except ValueError:
                    pass
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _error(source, key, f"entry [{i}][{c}] is not a finite number: {v!r}")
            vals.append(float(v))
        out.append(vals)
    return out


def _check_layer(data, source: str, base: Path | None) -> dict:
    """The values of one layer (a file, the flags, keywords), checked one by one."""
    if not isinstance(data, dict):
        raise InputError(
            f"{source}: a scenario must be a mapping of keys to values; got {type(data).__name__}"
        )
    keys = scenario_keys()
    out: dict[str, Any] = {}
    for raw_key, value in data.items():
        key = _SWEEP_FIELDS_INVERSE.get(raw_key, raw_key)
        if key in SWEEP_ONLY_KEYS:
            raise _error(
                source,
                key,
                "is a sweep key: run the file with 'newtonform sweep --config' (one run has no "
                f"{key.replace('_', ' ')})",
            )
        if key not in keys:
            raise InputError(
                f"{source}: unknown key {raw_key!r}; the nearest valid key is "
                f"{nearest_key(raw_key, keys)!r} (every key: docs/scenarios.md)"
            )
        if key in out:
            raise _error(source, key, f"given twice (as {key!r} and as {SWEEP_FIELDS[key]!r})")
        try:
            out[key] = _check_value(keys[key].option, key, value, source, base)
        except ScenarioError as exc:
            if raw_key == key:
                raise
            raise _error(source, raw_key, exc.detail) from None  # the spelling the file used
    if out.get("init") is not None and out.get("box") is not None:
        raise _error(
            source, "box", "init and box are alternatives (the starts are init, or random in the box)"
        )
    return out


def _check_value(opt: Option, key: str, value, source: str, base: Path | None):
    if key == "init" and hasattr(value, "tolist") and not isinstance(value, str):
        value = value.tolist()  # an array of positions
    if key == "world" and hasattr(value, "to_dict") and hasattr(value, "obstacles"):
        value = value.to_dict()  # a World
    if isinstance(value, dict):
        if key in ("formation", "world", "path"):
            return dict(value)
        raise _error(source, key, f"must be {opt.describe_range()}; got a mapping")
    if isinstance(value, (list, tuple)):
        if key == "init":
            return _check_rows(list(value), source, key)
        raise _error(
            source,
            key,
            "a list is a sweep axis: run the file with 'newtonform sweep --config'; a scenario of one run "
            "takes one value",
        )
    if value is None:
        if opt.default is None:
            return None
        raise _error(source, key, f"must be {opt.describe_range()}. Got null instead.")
    if isinstance(value, str) and opt.type in (float, int, bool):
        try:
            value = float(value) if opt.type is int and _is_number(value) else parse_option_text(opt, value)
        except InputError:
            raise _error(source, key, f"must be {opt.describe_range()}. Got {value!r} instead.") from None
    try:
        value = opt.check(value, "a scenario")
    except InputError:
        raise _error(source, key, f"must be {opt.describe_range()}. Got {value!r} instead.") from None
    if key in FILE_KEYS:
        if not value.strip():
            raise _error(source, key, "must not be empty")
        if key != "formation" or _is_file(value, base):
            return _relative(value, base)
    return value


_SWEEP_FIELDS_INVERSE = {v: k for k, v in SWEEP_FIELDS.items()}

#: ``The 'name' option of where must ...`` (Option.check's and newtonform._validation's template).
_OPTION_MESSAGE = re.compile(r"The '(?P<name>\w+)' (?:parameter|option) of .+? (?P<rest>must .*)", re.S)


@dataclass(frozen=True)
class Scenario:
    """One simulation, described by the keys of docs/scenarios.md; build with :func:`load_scenario`.

    Parameters
    ----------
    values : dict
        The given keys and their checked values (files as paths, inline values as
        mappings or lists); keys not given take their defaults.
    source : str, default "scenario"
        How errors name where the values came from (a file name).
    origins : dict, optional
        Key -> the source of that key's value, when layers were merged (:meth:`from_dict`
        with ``under``).

    Examples
    --------
    >>> import newtonform as nf
    >>> sc = nf.Scenario.from_dict({"formation": "paper-triangle", "steps": 50, "seed": 3})
    >>> traj = sc.simulate()
    >>> traj.positions.shape
    (51, 6, 2)
    """

    values: dict
    source: str = "scenario"
    origins: dict = field(default_factory=dict)

    # -- construction ---------------------------------------------------------------
    @classmethod
    def from_dict(
        cls,
        data: dict,
        *,
        source: str = "scenario",
        base_dir=None,
        under: Scenario | None = None,
    ) -> Scenario:
        """A scenario from a mapping of keys to values, optionally over another scenario.

        Parameters
        ----------
        data : dict
            Scenario keys (docs/scenarios.md) and their values.
        source : str
            How errors name ``data`` (a file name; :data:`FLAGS` for command-line flags,
            whose errors then name the flag).
        base_dir : path-like, optional
            The folder relative file paths in ``data`` are relative to (default: as given).
        under : Scenario, optional
            A scenario whose values ``data`` overrides (``init`` replaces ``box`` and
            the reverse).

        Raises
        ------
        InputError
            An unknown key (naming the nearest valid one), a value out of range, a list
            (a sweep axis), an option the chosen stage does not take.
        """
        base = None if base_dir is None else Path(base_dir)
        layer = _check_layer(data, source, base)
        values = dict(under.values) if under is not None else {}
        origins = dict(under.origins) if under is not None else {}
        if under is not None:
            origins = {k: origins.get(k, under.source) for k in values}
            for a, b in (("init", "box"), ("box", "init")):
                if layer.get(a) is not None:
                    values.pop(b, None)
        values.update(layer)
        origins.update({k: source for k in layer})
        return cls(values, source if under is None else under.source, origins)

    def replace(self, **changes) -> Scenario:
        """A copy with some keys changed (checked as in :meth:`from_dict`)."""
        return Scenario.from_dict(changes, source="Scenario.replace", under=self)

    def __post_init__(self):
        keys = scenario_keys()
        unknown = [k for k in self.values if k not in keys]
        if unknown:
            raise InputError(
                f"{self.source}: unknown key {unknown[0]!r}; the nearest valid key is "
                f"{nearest_key(unknown[0], keys)!r}"
            )
        from .pipeline import STAGE_KEYWORDS, registries

        regs = registries()
        for key, value in self.values.items():
            k = keys[key]
            if k.group == "run" or k.is_choice or value is None:
                continue
            if self.origins.get(key, self.source) == FLAGS:
                continue  # a flag: the stage refuses it in the one template, naming flags
            chosen = self.get(STAGE_KEYWORDS[k.group])
            if not any(o.name == key for o in regs[k.group][chosen].options):
                takers = [n for n, c in regs[k.group].items() if any(o.name == key for o in c.options)]
                raise self._error(
                    key,
                    f"{regs[k.group].label} {chosen!r} takes no option {key!r} (an option of "
                    f"{', '.join(takers)})",
                )

    def _error(self, key: str, detail: str) -> ScenarioError:
        return _error(self.origins.get(key, self.source), key, detail)

    def get(self, key: str):
        """The value of ``key``: the given one, else its default (None: computed by the stage)."""
        if key in self.values:
            return self.values[key]
        return scenario_keys()[key].option.default

    # -- the pieces of the run -------------------------------------------------------
    @cached_property
    def base_formation(self):
        """The :class:`~newtonform.formation.Formation` of ``formation`` (before ``graph``)."""
        from .formation import Formation, _formation_from_mapping
        from .shapes import get_formation

        value = self.get("formation")
        if value is None:
            raise InputError(f"{self.source}: no formation: give the key 'formation'")
        storage = self.get("distance_storage")
        try:
            if isinstance(value, dict):
                where = _place(self.origins.get("formation", self.source), "formation")
                return _formation_from_mapping(value, where, storage, default_name="formation")
            if _is_file(value, None):
                return Formation.from_file(value, distance_storage=storage)
            return get_formation(value, distance_storage=storage)
        except InputError as exc:
            origin = self.origins.get("formation", self.source)
            if isinstance(exc, ScenarioError) or origin == FLAGS or isinstance(value, dict):
                raise  # the message names the flag, the file or the key already
            raise _same_type(exc, f"{_place(origin, 'formation')}: {exc}") from None

    @cached_property
    def formation(self):
        """The run's formation: :attr:`base_formation` with ``graph`` applied."""
        f = self.base_formation
        graph = self.get("graph")
        if graph is None:
            return f
        from .graphs import with_graph

        try:
            return with_graph(f, graph, seed=self.get("seed"))
        except InputError as exc:
            raise self._error("graph", str(exc)) from None

    @cached_property
    def _scene_objects(self) -> dict:
        """``world`` and ``path`` given inline, as World and ReferencePath objects."""
        out = {}
        if isinstance(self.get("world"), dict):
            from .world import World

            where = _place(self.origins.get("world", self.source), "world")
            out["world"] = World.from_dict(self.get("world"), where=where)
        if isinstance(self.get("path"), dict):
            from .reference import ReferencePath

            where = _place(self.origins.get("path", self.source), "path")
            out["path"] = ReferencePath.from_dict(self.get("path"), where=where, name="inline")
        return out

    def stage_keywords(self) -> dict:
        """The stage choices and options given, as keywords of :func:`newtonform.simulate`.

        Inline worlds and paths are built (a World, a ReferencePath); files stay paths.
        """
        keys = scenario_keys()
        out = {k: v for k, v in self.values.items() if keys[k].group != "run" and v is not None}
        out.pop("method", None)
        out.update(self._scene_objects)
        return out

    @property
    def initial_positions(self):
        """The starts, shape ``(n_robots, dim)``: ``init`` (a file or inline), else random in the box."""
        return self.initial_state[0]

    @property
    def initial_headings(self):
        """The headings at step 0, shape ``(n_robots,)``, when ``init`` gives them; else None."""
        return self.initial_state[1]

    @cached_property
    def initial_state(self):
        """``(positions (n_robots, dim), headings (n_robots,) or None)`` of the start.

        ``init`` as a CSV file (a last column ``heading`` gives the headings,
        :func:`newtonform.io.read_initial_state_csv`) or inline rows (``dim`` numbers, or
        ``dim + 1`` ending in the heading), else random positions in the box and no headings.
        """
        import numpy as np

        from .io import read_initial_state_csv
        from .simulation import random_initial_positions

        f = self.formation
        init = self.get("init")
        if isinstance(init, str):
            try:
                return read_initial_state_csv(init, n_robots=f.n_robots, dim=f.dim)
            except InputError as exc:
                raise self._error("init", str(exc)) from None
        if init is not None:
            x = np.array(init, dtype=float)
            if x.ndim != 2 or x.shape[0] != f.n_robots or x.shape[1] not in (f.dim, f.dim + 1):
                got = f"{x.shape[0]} rows of {x.shape[1]} numbers" if x.ndim == 2 else f"shape {x.shape}"
                raise self._error(
                    "init",
                    f"{got}; formation {f.name!r} has {f.n_robots} robots in {f.dim}-D "
                    f"(rows of {f.dim} coordinates, optionally followed by a heading)",
                )
            if x.shape[1] == f.dim + 1:
                return np.ascontiguousarray(x[:, :-1]), x[:, -1].copy()
            return x, None
        kw = self.stage_keywords()
        try:
            x0 = random_initial_positions(
                f,
                rng=self.get("seed"),
                box=(0.0, self.get("box")),
                world=kw.get("world"),
                robot_radius=kw.get("robot_radius"),
            )
            return x0, None
        except InputError as exc:
            if self.source == FLAGS:
                raise
            raise _same_type(exc, f"{self.source}: {exc}") from None

    @cached_property
    def pipeline(self):
        """The :class:`~newtonform.pipeline.Pipeline` of the scenario's stages (validated)."""
        from .pipeline import build_pipeline

        formation = self.formation
        stages = self.stage_keywords()
        try:
            return build_pipeline(formation, method=self.get("method"), **stages)
        except ScenarioError:
            raise
        except InputError as exc:
            m = _OPTION_MESSAGE.fullmatch(str(exc))
            if m and m["name"] in self.values and self.origins.get(m["name"], self.source) != FLAGS:
                raise self._error(m["name"], m["rest"]) from None
            if self.source == FLAGS or (m and self.origins.get(m["name"]) == FLAGS):
                raise
            raise _same_type(exc, f"{self.source}: {exc}") from None

    @property
    def record_every(self) -> int:
        """``record_every``, or its default for this formation and number of steps."""
        k = self.get("record_every")
        return k if k is not None else default_record_every(self.get("steps"), self.formation.n_robots)

    def validate(self) -> Scenario:
        """Read every file and build the formation, the starts and the pipeline; returns ``self``.

        Raises
        ------
        InputError
            The first problem, naming the key (or the file) and what is wrong.
        """
        self.pipeline  # noqa: B018 - builds the formation and checks every stage
        self.initial_state  # noqa: B018
        return self

    # -- running and writing -----------------------------------------------------------
    def simulate(self, *, progress: bool | str = False):
        """Run the scenario: :func:`newtonform.simulate` with its values.

        Parameters
        ----------
        progress : bool or str
            As in :func:`newtonform.simulate`.

        Returns
        -------
        Trajectory
            ``positions`` has shape ``(n_records, n_robots, dim)``.
        """
        from ._version import __version__
        from .simulation import simulate

        self.validate()
        init = self.get("init")
        headings = self.initial_headings
        return simulate(
            self.formation,
            self.initial_positions,
            n_steps=self.get("steps"),
            step_size=self.get("step_size"),
            method=self.get("method"),
            seed=self.get("seed"),
            tolerance=self.get("tolerance"),
            window=self.get("window"),
            record_every=self.record_every,
            progress=progress,
            meta={
                "seed": self.get("seed"),
                "init": init if isinstance(init, str) or init is None else "inline",
                "box": None if init is not None else self.get("box"),
                "step_size": self.get("step_size"),
                "version": __version__,
            },
            **({} if headings is None else {"initial_headings": headings}),
            **self.stage_keywords(),
        )

    def to_dict(self) -> dict:
        """The resolved scenario: every key of the run and of its chosen stages, with its value.

        Files are read and inlined (formation files, the world, the path, the starts of
        ``init``), so the mapping is self-sufficient; a built-in formation stays its name.
        ``None`` (YAML ``null``) is an option computed by its stage. Running the result
        gives the same trajectory, bit for bit.
        """
        import numpy as np

        from ._yaml import read_yaml_file
        from .pipeline import STAGE_KEYWORDS

        self.validate()
        out: dict[str, Any] = {}
        formation = self.get("formation")
        if isinstance(formation, str) and _is_file(formation, None):
            formation = read_yaml_file(formation, f"formation file {formation!r}")
            formation = {"name": Path(self.get("formation")).stem, **formation}
        out["formation"] = formation
        out["distance_storage"] = self.base_formation.distance_storage
        out["graph"] = self.get("graph")
        if self.get("init") is not None:
            x, headings = self.initial_state
            out["init"] = (x if headings is None else np.column_stack([x, headings])).tolist()
        else:
            out["box"] = self.get("box")
        for key in ("seed", "steps", "step_size", "tolerance", "window"):
            out[key] = self.get(key)
        out["record_every"] = self.record_every
        for kind, stage in self.pipeline.stages().items():
            out[STAGE_KEYWORDS[kind]] = stage.name
            for name in stage.values:
                value = self.get(name)
                if name in ("world", "path") and isinstance(value, str):
                    value = read_yaml_file(value, f"{name} file {value!r}")
                out[name] = value
        return out

    def to_yaml(self) -> str:
        """:meth:`to_dict` as YAML text, with a header saying how to run it."""
        import yaml

        from ._version import __version__

        head = (
            f"# The resolved scenario of a newtonform {__version__} run: every value, files inlined.\n"
            "# Run it again with: newtonform simulate --scenario scenario.yaml --output-dir DIR\n"
        )

        class Dumper(yaml.SafeDumper):
            pass

        def rows(dumper, data):  # [x, y] on one line; lists of lists and of mappings in blocks
            flat = not any(isinstance(v, (list, dict)) for v in data)
            return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flat)

        Dumper.add_representer(list, rows)
        text = yaml.dump(self.to_dict(), Dumper=Dumper, sort_keys=False, default_flow_style=False, width=100)
        return head + text

    def write(self, path) -> Path:
        """Write :meth:`to_yaml` to ``path`` (a run directory's ``scenario.yaml``)."""
        path = Path(path)
        path.write_text(self.to_yaml(), encoding="utf-8")
        return path


def load_scenario(path, **overrides) -> Scenario:
    """Read a scenario file; paths inside it are relative to its folder.

    Parameters
    ----------
    path : path-like
        A YAML file whose keys are listed in docs/scenarios.md (a run directory's
        ``scenario.yaml`` is one).
    **overrides
        Keys that replace the file's (``steps=100``, ``noise_std=0.05``).

    Returns
    -------
    Scenario
        Validated: its files are read, its formation, starts and pipeline built.

    Raises
    ------
    InputError
        A missing or invalid file, an unknown key (naming the nearest valid key), a
        bad value (naming the key).

    Examples
    --------
    >>> import newtonform as nf  # doctest: +SKIP
    >>> traj = nf.load_scenario("runs/one/scenario.yaml").simulate()  # doctest: +SKIP
    """
    from ._yaml import read_yaml_file

    path = Path(path)
    where = f"scenario file {str(path)!r}"
    data = read_yaml_file(path, where)
    sc = Scenario.from_dict({} if data is None else data, source=where, base_dir=path.parent)
    if overrides:
        sc = Scenario.from_dict(overrides, source="load_scenario", under=sc)
    return sc.validate()


def as_sweep_keys(data: dict, *, source: str, base_dir=None) -> dict:
    """A sweep config's mapping with the scenario spellings of its keys made SweepSpec fields.

    A sweep config is a scenario with lists where the sweep varies: ``formation``,
    ``method``, ``step_size``, ``box``, ``steps`` and ``window`` stand for the fields
    ``formations``, ``methods``, ``step_sizes``, ``boxes``, ``n_steps`` and
    ``oscillation_window`` (:data:`SWEEP_FIELDS`; either spelling, not both). Relative
    files (formation files, ``world``, ``path``) become relative to ``base_dir``.

    Raises
    ------
    InputError
        Both spellings of a field, a key of one run only (:data:`SIMULATE_ONLY_KEYS`),
        or an inline formation, world or path (a sweep takes them as files).
    """
    base = None if base_dir is None else Path(base_dir)
    keys = scenario_keys()
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = SWEEP_FIELDS.get(key, key)
        if name in out:
            raise InputError(
                f"{source}: keys {_SWEEP_FIELDS_INVERSE[name]!r} and {name!r} give the same field"
            )
        if key in SIMULATE_ONLY_KEYS:
            if value is None:
                continue
            raise InputError(
                f"{source}: key {key!r} belongs to one run (newtonform simulate), not to a sweep, which "
                "draws every trial's start from box and seed and records no trajectories; leave it out"
            )
        if value is None and key in keys and keys[key].group != "run" and keys[key].option.default is None:
            continue  # null: the option's default
        items = value if isinstance(value, list) else [value]
        if key in ("formation", "formations", "world", "path"):
            if any(isinstance(v, dict) for v in items):
                raise InputError(
                    f"{source}, key {key!r}: a sweep takes a {key.rstrip('s')} as a name or a file, not "
                    "inline: write it to a YAML file and give the file's path"
                )
            if base is not None:
                items = [
                    _relative(v, base)
                    if isinstance(v, str)
                    and (key in ("world", "path") or Path(v).suffix.lower() in (".yaml", ".yml"))
                    else v
                    for v in items
                ]
                value = items if isinstance(value, list) else items[0]
        out[name] = value
    return out
