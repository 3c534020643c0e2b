"""The interface shared by every formation law.

A law is bound to one :class:`~newtonform.formation.Formation` and maps a
batch of positions to the moves of one synchronous step (every robot moves from
the step-``k`` positions, docs/paper-reading.md section 2).

Shapes: positions ``(n_trials, n_robots, dim)``; step sizes
``(n_trials, n_robots)``.
"""

from __future__ import annotations

import inspect
from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..exceptions import InputError
from ..formation import Formation
from ..options import Option, Stage

__all__ = ["Law", "CompiledLaw", "StepOutput", "GAIN_OPTION"]


#: The gain option of the baselines (gradient laws, consensus): None means each law's
#: default, 1 over a Gershgorin bound on the Hessian at the formation.
GAIN_OPTION = Option(
    "gain",
    float,
    None,
    "gain of the baseline laws (default: 1 / a Gershgorin bound on the Hessian at the formation)",
    low=0.0,
    low_open=True,
)


@dataclass
class StepOutput:
    """What one law step produces for a batch.

    Attributes
    ----------
    displacement : ndarray, shape (n_trials, n_robots, dim)
        The move of each robot; its norm is at most the robot's step size.
    max_error : ndarray, shape (n_trials, n_robots)
        ``max_j xi_ij(k)`` over robot ``i``'s neighbours (eq. 18), from the
        step-``k`` positions.
    min_distance : ndarray, shape (n_trials,)
        Smallest distance between any two robots at step ``k``.
    n_degenerate : ndarray of int, shape (n_trials,)
        Pairs (or robots) whose update was degenerate at step ``k``: singular
        Jacobians, coincident robots, interpolation nodes that coincide.
    """

    displacement: np.ndarray
    max_error: np.ndarray
    min_distance: np.ndarray
    n_degenerate: np.ndarray


class Law(Stage):
    """Base class of formation laws (the ``law`` stage of the pipeline).

    Subclasses set ``name`` (the registry and CLI name), may set ``min_dim``,
    declare their ``options`` (:class:`~newtonform.options.Option`) and
    implement :meth:`_step`. A law that has a compiled implementation returns
    its arguments from :meth:`kernel`; a subclass that overrides ``_step``
    without overriding ``kernel`` runs in Python (the override is honoured).

    Parameters
    ----------
    formation : Formation
        The formation to reach.
    **options
        The options the class declares (validated).
    """

    kind: ClassVar[str] = "law"
    min_dim: ClassVar[int] = 1
    #: Whether :meth:`_step` takes ``own`` (each robot's position at its observations' time
    #: stamp): set for each subclass from its ``_step``'s signature.
    _takes_own: ClassVar[bool] = False

    def __init__(self, formation: Formation, **options):
        super().__init__(**options)
        if not isinstance(formation, Formation):
            raise InputError(f"{self.name} needs a Formation; got {type(formation).__name__}")
        if formation.dim < self.min_dim:
            raise InputError(
                f"{self.name} needs dim >= {self.min_dim}; formation {formation.name!r} is {formation.dim}-D"
            )
        self.formation = formation

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "_step" in cls.__dict__ and "kernel" not in cls.__dict__:
            cls.kernel = Law.kernel  # a new Python step is not what an inherited kernel computes
        if "_step" in cls.__dict__:
            cls._takes_own = "own" in inspect.signature(cls._step).parameters

    def numpy_step_bytes(self, n_trials: int) -> float:
        """Bytes of the temporaries one step of the NumPy reference builds for ``n_trials`` trials.

        About ``4 dim + 8`` float64 arrays of shape ``(n_trials, n_robots, n_robots)``
        (:mod:`newtonform.laws._geometry`: differences, unit vectors, moving targets,
        distances, gaps, errors, masks). What :func:`newtonform.simulate_batch` checks
        against the available memory before it runs the NumPy loop.
        """
        f = self.formation
        return 8.0 * n_trials * float(f.n_robots) ** 2 * (4 * f.dim + 8)

    @property
    def distance_matrix(self) -> np.ndarray:
        """The desired distances as an ``(n_robots, n_robots)`` array, for the NumPy references.

        ``formation.distances`` itself, or, for a formation with template storage, the
        matrix computed once from the template (the compiled laws never need it).
        """
        d = self.formation.distances
        if isinstance(d, np.ndarray):
            return d
        cached = self.__dict__.get("_distance_matrix")
        if cached is None:
            cached = self.__dict__["_distance_matrix"] = np.asarray(d)
        return cached

    @property
    def config(self) -> dict:
        """The law's options as used (computed defaults filled in), as recorded in results."""
        return dict(self.values)

    def step(
        self,
        positions: np.ndarray,
        step_sizes: np.ndarray,
        *,
        observed: np.ndarray | None = None,
        visible: np.ndarray | None = None,
        own: np.ndarray | None = None,
    ) -> StepOutput:
        """One step of every robot in every trial.

        Parameters
        ----------
        positions : ndarray, shape (n_trials, n_robots, dim)
            True positions; each robot knows its own exactly.
        step_sizes : ndarray, shape (n_trials, n_robots)
            ``lambda_i`` of each robot.
        observed : ndarray, shape (n_trials, n_robots, n_robots, dim), optional
            ``observed[t, i, j]``: what robot ``i`` knows of robot ``j``'s position
            (the sensing stage); default the true positions.
        visible : ndarray of bool, shape (n_trials, n_robots, n_robots), optional
            ``visible[t, i, j]``: robot ``i`` uses robot ``j`` this step (it is a
            neighbour in the formation's graph and within sensing range);
            default the formation's adjacency.
        own : ndarray, shape (n_trials, n_robots, dim), optional
            Each robot's own position at the time stamp of its observations (under a
            sensing delay of D steps, ``X_i(k - D)``); default ``positions``. Only laws
            whose ``_step`` takes an ``own`` argument get it.

        Returns
        -------
        StepOutput
            ``max_error`` is what each robot measures from its observations.
        """
        f = self.formation
        if positions.ndim != 3 or positions.shape[1:] != (f.n_robots, f.dim):
            raise InputError(
                f"positions must have shape (n_trials, {f.n_robots}, {f.dim}); got {positions.shape}"
            )
        if step_sizes.shape != positions.shape[:2]:
            raise InputError(f"step_sizes must have shape {positions.shape[:2]}; got {step_sizes.shape}")
        t, n, dim = positions.shape
        if observed is not None and observed.shape != (t, n, n, dim):
            raise InputError(f"observed must have shape {(t, n, n, dim)}; got {observed.shape}")
        if visible is not None and (visible.shape != (t, n, n) or visible.dtype != bool):
            raise InputError(f"visible must be a bool array of shape {(t, n, n)}")
        if own is not None and np.shape(own) != positions.shape:
            raise InputError(f"own must have shape {positions.shape}; got {np.shape(own)}")
        if own is not None and self._takes_own:
            return self._step(positions, step_sizes, observed, visible, own=own)
        return self._step(positions, step_sizes, observed, visible)

    @abstractmethod
    def _step(self, positions, step_sizes, observed, visible) -> StepOutput:
        """Compute the step; inputs are already validated (``observed``, ``visible`` may be None)."""

    def __repr__(self) -> str:
        opts = "".join(f", {k}={v!r}" for k, v in self.config.items())
        return f"{type(self).__name__}({self.formation.name!r}{opts})"


class CompiledLaw(Law):
    """A law whose :meth:`step` runs the compiled kernel that :meth:`kernel` describes.

    Subclasses implement :meth:`kernel` (a ``newtonform.kernels.LawSpec``); the fused
    engine runs the same kernel, so one step here and one step there give the same
    numbers.
    """

    def _step(self, positions, step_sizes, observed, visible) -> StepOutput:
        from ..kernels.step import kernel_step

        out = kernel_step(
            self.kernel(), positions, step_sizes, self.formation, observed=observed, visible=visible
        )
        return StepOutput(out.displacement, out.max_error, out.min_distance, out.n_degenerate)
