"""The step pipeline of a simulation: one stage of each kind, built from names and options.

:func:`build_pipeline` turns the keywords of :func:`newtonform.simulate` (stage
names or objects, plus options of any stage) into a :class:`Pipeline`. Each
option goes to the one stage kind that declares it
(:func:`newtonform.pipeline.option_table`), so ``noise_std=0.05`` reaches the
sensing stage and ``weighting="sum"`` the law, with no special case for either.
:meth:`Pipeline.params` is what results record: the stage names (columns
``method``, ``sensing``, ``safety``, ``vehicle``, ``schedule``, ``step_rule``) and
every option of every registered stage (missing where the chosen stage does
not take it).
"""

from __future__ import annotations

from dataclasses import dataclass

from .exceptions import InputError
from .options import STAGE_KINDS, Option, Registry, Stage

__all__ = ["Pipeline", "build_pipeline", "STAGE_KEYWORDS", "pipeline_columns", "registries", "option_table"]

#: The keyword (and results column) that chooses each stage kind.
STAGE_KEYWORDS = {kind: ("method" if kind == "law" else kind) for kind in STAGE_KINDS}


_REGISTRIES: dict[str, Registry] = {}


def registries() -> dict[str, Registry]:
    """The registry of every stage kind, in :data:`STAGE_KINDS` order (imports the stage modules)."""
    if not _REGISTRIES:
        from .laws import LAWS
        from .safety import SAFETY_FILTERS
        from .schedule import SCHEDULES
        from .sensing import SENSING
        from .step_size import STEP_RULES
        from .vehicles import VEHICLES

        for reg in (SENSING, LAWS, SAFETY_FILTERS, VEHICLES, SCHEDULES, STEP_RULES):
            _REGISTRIES[reg.kind] = reg
    return {k: _REGISTRIES[k] for k in STAGE_KINDS}


def option_table() -> dict[str, tuple[str, Option]]:
    """Every option of every registered stage: name -> (stage kind, Option).

    Raises TypeError if two kinds declare the same option name (names must be
    unique across kinds, so that a keyword or flag goes to exactly one stage).
    """
    out: dict[str, tuple[str, Option]] = {}
    for kind, reg in registries().items():
        for name, opt in reg.options().items():
            if name in out and out[name][0] != kind:
                raise TypeError(f"option {name!r} is declared by both {out[name][0]} and {kind} stages")
            if name in STAGE_KINDS or name == "method":
                raise TypeError(f"option name {name!r} is reserved for a stage choice")
            out.setdefault(name, (kind, opt))
    return out


@dataclass(frozen=True)
class Pipeline:
    """The stages of one simulation, in step order.

    Attributes
    ----------
    sensing, law, safety, vehicle, schedule, step_rule : Stage
    """

    sensing: Stage
    law: Stage
    safety: Stage
    vehicle: Stage
    schedule: Stage
    step_rule: Stage

    def stages(self) -> dict[str, Stage]:
        """The stages by kind, in step order."""
        return {kind: getattr(self, kind) for kind in STAGE_KINDS}

    @property
    def is_ideal(self) -> bool:
        """The paper's world: exact sensing, synchronous updates, no filter, single integrators."""
        return (
            self.sensing.is_ideal
            and self.schedule.is_synchronous
            and self.safety.name == "none"
            and self.vehicle.name == "single-integrator"
        )

    @property
    def draws_random_numbers(self) -> bool:
        """Whether some stage draws from the trials' random keys (noise, delay, loss, asynchrony...).

        Without, the keys (``simulate_batch``'s ``seed``) change nothing.
        """
        return bool(
            self.sensing.needs_knowledge or not self.schedule.is_synchronous or self.vehicle.uses_keys
        )

    @property
    def is_stochastic(self) -> bool:
        """Whether the observations are noisy (the error then never settles at zero)."""
        return bool(getattr(self.sensing, "is_stochastic", False))

    @property
    def moves_target(self) -> bool:
        """Whether the formation follows a reference path (its target moves every step)."""
        return getattr(self.safety, "values", {}).get("path") is not None

    @property
    def needs_window(self) -> bool:
        """Whether convergence is the window rule: noisy observations or a moving target.

        The max pair error then need not settle, so a run converges only if it stays
        below the tolerance over the whole last ``window`` steps
        (:attr:`newtonform.trajectory.Trajectory.convergence_window`).
        """
        return self.is_stochastic or self.moves_target

    def params(self) -> dict:
        """Stage names and the value of every registered option (None where not taken)."""
        out = {STAGE_KEYWORDS[k]: s.name for k, s in self.stages().items()}
        taken = {}
        for s in self.stages().values():
            taken.update(s.values)
        for name in option_table():
            out[name] = taken.get(name)
        return out

    def compiled(self):
        """Every stage's compiled arguments (a dict by kind), or None if some stage runs only in Python."""
        out = {}
        for kind, s in self.stages().items():
            k = s.kernel()
            if k is None and not (kind == "sensing" and s.is_ideal):
                return None
            out[kind] = k
        return out


def pipeline_columns() -> list[str]:
    """The results columns of a pipeline: the stage choices, then every option."""
    return [*STAGE_KEYWORDS.values(), *option_table()]


def build_pipeline(
    formation,
    *,
    method=None,
    sensing=None,
    safety=None,
    vehicle=None,
    schedule=None,
    step_rule=None,
    **options,
) -> Pipeline:
    """The pipeline for ``formation`` from stage names (or objects) and options.

    Parameters
    ----------
    formation : Formation
        The formation the law is bound to.
    method, sensing, safety, vehicle, schedule, step_rule : str or Stage, optional
        Registered names (default each registry's default) or stage objects.
    **options
        Options of any stage (``weighting``, ``gain``, ``noise_std``,
        ``update_prob``, ...): each goes to the stage kind that declares it.

    Raises
    ------
    InputError
        An unknown name or option, or an option the chosen stage does not take.
    """
    table = option_table()
    per_kind: dict[str, dict] = {kind: {} for kind in STAGE_KINDS}
    for name, value in options.items():
        if name not in table:
            raise InputError(f"unknown option {name!r}; the options are: {', '.join(sorted(table))}")
        per_kind[table[name][0]][name] = value
    regs = registries()
    chosen = {
        "sensing": sensing,
        "law": method,
        "safety": safety,
        "vehicle": vehicle,
        "schedule": schedule,
        "step_rule": step_rule,
    }
    stages = {}
    for kind in STAGE_KINDS:
        if kind == "law":
            from .laws import make_law

            choice = regs["law"].default if chosen["law"] is None else chosen["law"]
            stages[kind] = make_law(choice, formation, **per_kind[kind])
            law = stages[kind]
            if law.formation is not formation and not _same_formation(law.formation, formation):
                raise InputError("the law passed as method is bound to a different formation")
        else:
            stages[kind] = regs[kind].make(chosen[kind], **per_kind[kind])
    return Pipeline(**stages)


def _same_formation(a, b) -> bool:
    """Whether two formations have the same desired distances (templates for template storage)."""
    import numpy as np

    if a.n_robots != b.n_robots:
        return False
    if a.distance_storage == b.distance_storage == "template":
        return bool(np.array_equal(a.template, b.template))
    return bool(np.array_equal(np.asarray(a.distances), np.asarray(b.distances)))
