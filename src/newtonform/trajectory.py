"""Simulation results: one trial (:class:`Trajectory`) or a batch (:class:`BatchResult`).

Convergence is defined on the maximum pair error ``max_ij xi_ij(k)`` over the
formation's controlled pairs (eq. 18), from the true positions: a run has
converged when that maximum is below ``tolerance`` at the final step, and its
convergence step is the first step ``K`` from which it stays below
``tolerance`` to the end. With sensing noise the error never settles at zero,
so a noisy run converges only if it stays below ``tolerance`` for the whole of
the last ``window`` steps (``K <= n_steps - window + 1``). The default
tolerance is :data:`~newtonform._tolerances.DEFAULT_TOLERANCE` = 0.05 (five
times the paper's ``lambda = 0.01``, above the fixed-step oscillation of about
``lambda``).

Steady-state error: the mean and the 95th percentile of the max pair error over
the last ``window`` steps (:func:`newtonform.metrics.steady_state_error`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .adjacency import EdgeAdjacency
from .exceptions import InputError
from .formation import Formation, TemplateDistances
from .metrics import (
    convergence_steps,
    edge_errors,
    error_stats,
    failure_columns,
    mean_edge_error,
    pair_distances,
    steady_state_error,
)

__all__ = ["Trajectory", "BatchResult", "STATUS_MESSAGES", "STALL_FRACTION", "classify_status"]

#: A run that has not converged is *stuck* when its max pair error fell by less than this
#: fraction of the tolerance over its last ``window`` steps (:func:`classify_status`).
STALL_FRACTION = 0.1


STATUS_MESSAGES = {
    "converged": "converged: the max pair error stayed below {tol:g} from step {step} on (final {err:.3g})",
    "not_converged": "not converged: the max pair error is {err:.3g} > tolerance {tol:g} after "
    "{n_steps} steps{advice}",
    "failed": "failed: a non-finite move appeared and the trial was frozen; please report the "
    "initial positions",
    "deadlock": "deadlock: the max pair error is stuck at {err:.3g} > tolerance {tol:g} while the safety "
    "filter holds the robots back; try another start, a smaller robot radius or margin, or a larger gamma",
    "stalled": "stalled: the max pair error is stuck at {err:.3g} > tolerance {tol:g} without the safety "
    "filter acting (a local minimum or a persistent oscillation of the law){advice}",
}


def classify_status(max_error, tolerance: float, window: int, converged, failed, last_filter_step):
    """The status of each run: converged, deadlock, stalled, not_converged or failed.

    A run that has neither converged nor failed is *stuck* when it has at least
    ``window`` steps and its max pair error fell by less than ``STALL_FRACTION *
    tolerance`` over the last ``window`` steps (``max_error[n - window] - max_error[n]``).
    A stuck run is a ``deadlock`` when the safety filter changed some move in that window
    (``last_filter_step >= n - window``), else ``stalled`` (a local minimum of the law
    without the filter); a run still making progress is ``not_converged``.

    Parameters
    ----------
    max_error : (..., n_steps + 1)
    converged, failed : bool (...)
    last_filter_step : int (...)
        Last step whose moves the filter changed, -1 if none.

    Returns
    -------
    ndarray of str (object), shape (...)
    """
    err = np.asarray(max_error, dtype=float)
    n = err.shape[-1] - 1
    w = int(window)
    out = np.where(
        np.asarray(failed), "failed", np.where(np.asarray(converged), "converged", "not_converged")
    )
    out = np.asarray(out, dtype=object)
    if n >= w and n > 0:
        progress = err[..., n - w] - err[..., n]
        stuck = (out == "not_converged") & ~(progress >= STALL_FRACTION * tolerance)
        acting = np.asarray(last_filter_step) >= n - w
        out = np.where(stuck & acting, "deadlock", np.where(stuck, "stalled", out)).astype(object)
    return out


def _graph_arrays(formation: Formation) -> dict:
    """The graph as :meth:`Trajectory.save` stores it: an edge list as ``edges`` (not the
    ``(n, n)`` adjacency it stands for), a dense adjacency as ``adjacency``."""
    if isinstance(formation.adjacency, EdgeAdjacency):
        return {"edges": formation.adjacency.edges}
    return {"adjacency": formation.adjacency}


@dataclass
class Trajectory:
    """One simulated run.

    Attributes
    ----------
    formation : Formation
    method : str
    config : dict
        Law options (e.g. ``{"weighting": "error"}``).
    steps : ndarray of int, shape (n_records,)
        The steps at which positions were recorded (``0..n_steps`` by default).
    positions : ndarray, shape (n_records, n_robots, dim)
        ``positions[r]`` is the configuration at step ``steps[r]``.
    step_sizes : ndarray, shape (n_records, n_robots)
        ``lambda_i`` in force at the recorded steps.
    max_error : ndarray, shape (n_steps + 1,)
        ``max_ij xi_ij(k)`` over controlled pairs, every step.
    tolerance : float
    params : dict
        The pipeline that ran: stage names (``method``, ``sensing``, ``safety``,
        ``vehicle``, ``schedule``, ``step_rule``) and every option's value
        (:meth:`newtonform.pipeline.Pipeline.params`).
    min_distance : float
        Closest approach of any two robots over the run.
    path_length : ndarray, shape (n_robots,)
        Distance travelled by each robot.
    n_degenerate : int
        Degenerate pair updates over the run (singular Jacobians, coincident robots).
    failed : bool
    meta : dict
        Free metadata (seed, initial box, ...), saved with the trajectory.
    window : int
        Final steps of the steady-state statistics (and of the noisy convergence test).
    stochastic : bool
        Whether the observations were noisy (see the module docstring).
    n_collisions, n_colliding_pairs, first_collision_step, n_obstacle_collisions : int
        Contacts against ``formation.robot_radius`` (:data:`newtonform.metrics.SCENE_METRICS`).
    min_obstacle_clearance : float
    n_filter_stops, n_filter_active, last_filter_step : int
        Steps the safety filter stopped the robots / changed a move; the last such step.
    n_filter_relaxed : int
        Steps in which the filter's QP was infeasible and its violated rows were relaxed
        (the robots moved; ``docs/safety.md``).
    tracking_error, motion_shape_error : ndarray, shape (n_steps + 1,), or None
        With a reference path: ``||centroid - reference point||`` and the Procrustes
        shape error at every step.
    headings : ndarray, shape (n_records, n_robots), or None
        Unicycles: each robot's heading (radians) at the recorded steps.
    velocities : ndarray, shape (n_records, n_robots, dim), or None
        Double integrators: each robot's velocity at the recorded steps.
    n_saturated : int
        Vehicle commands cut by the vehicle's limits, summed over steps and robots.
    max_waypoint_lag : float
        Largest distance between a robot's controlled point and its waypoint after
        a step (0 for single integrators; ``docs/vehicles.md``).
    """

    formation: Formation
    method: str
    config: dict
    steps: np.ndarray
    positions: np.ndarray
    step_sizes: np.ndarray
    max_error: np.ndarray
    tolerance: float
    params: dict
    min_distance: float
    path_length: np.ndarray
    n_degenerate: int = 0
    failed: bool = False
    meta: dict = field(default_factory=dict)
    window: int = 100
    stochastic: bool = False
    n_collisions: int = 0
    n_colliding_pairs: int = 0
    first_collision_step: int = -1
    n_obstacle_collisions: int = 0
    min_obstacle_clearance: float = float("inf")
    n_filter_stops: int = 0
    n_filter_active: int = 0
    n_filter_relaxed: int = 0
    last_filter_step: int = -1
    tracking_error: np.ndarray | None = None
    motion_shape_error: np.ndarray | None = None
    headings: np.ndarray | None = None
    velocities: np.ndarray | None = None
    n_saturated: int = 0
    max_waypoint_lag: float = 0.0

    # -- derived ------------------------------------------------------------------
    def __repr__(self) -> str:  # a line, not every array
        rule = (self.params or {}).get("step_rule")
        return (
            f"Trajectory(formation={self.formation.name!r}, method={self.method!r}, "
            f"step_rule={rule!r}, n_robots={self.n_robots}, dim={self.dim}, n_steps={self.n_steps}, "
            f"status={self.status!r}, final_max_error={self.final_max_error:.3g})"
        )

    @property
    def n_steps(self) -> int:
        return int(self.max_error.shape[0] - 1)

    @property
    def n_robots(self) -> int:
        return self.formation.n_robots

    @property
    def dim(self) -> int:
        return self.formation.dim

    @property
    def final_positions(self) -> np.ndarray:
        """Shape ``(n_robots, dim)``."""
        return self.positions[-1]

    @property
    def convergence_step(self) -> int | None:
        """First step from which the max error stays below tolerance, or None.

        With noisy observations, None unless that step is at most
        ``n_steps - window + 1`` (below tolerance for the whole last window).
        """
        k = int(convergence_steps(self.max_error, self.tolerance, self.window if self.stochastic else 1))
        return None if k < 0 else k

    @property
    def adaptive(self) -> bool:
        """Whether the paper's adaptive step-size rule ran."""
        return self.params.get("step_rule") == "adaptive"

    @property
    def steady_error(self) -> tuple[float, float]:
        """Mean and 95th percentile of the max pair error over the last ``window`` steps."""
        m, p95 = steady_state_error(self.max_error, self.window)
        return float(m), float(p95)

    @property
    def converged(self) -> bool:
        return self.convergence_step is not None and not self.failed

    @property
    def status(self) -> str:
        """``"converged"``, ``"deadlock"``, ``"stalled"``, ``"not_converged"`` or ``"failed"``.

        See :func:`classify_status`.
        """
        return str(
            classify_status(
                self.max_error,
                self.tolerance,
                self.window,
                self.converged,
                self.failed,
                self.last_filter_step,
            )
        )

    @property
    def min_clearance(self) -> float:
        """Closest approach minus ``2 robot_radius`` (negative: two robots overlapped)."""
        return self.min_distance - 2.0 * self.formation.robot_radius

    @property
    def message(self) -> str:
        """A sentence on the status and what to do about it."""
        status = self.status
        if self.stochastic and status in ("not_converged", "stalled"):
            mean, p95 = self.steady_error
            return (
                "not converged: with noisy observations the max pair error must stay below "
                f"{self.tolerance:g} for the last {self.window} steps; over them its mean is {mean:.3g} and "
                "its 95th percentile "
                f"{p95:.3g} (the noise floor); run more steps, lower the noise or raise the tolerance"
            )
        return STATUS_MESSAGES[status].format(
            advice=_advice(self),
            tol=self.tolerance,
            step=self.convergence_step,
            err=self.final_max_error,
            n_steps=self.n_steps,
        )

    def distances(self) -> np.ndarray:
        """Inter-robot distances at the recorded steps, shape ``(n_records, n, n)``."""
        return pair_distances(self.positions)

    def pair_errors(self) -> np.ndarray:
        """``xi_ij(k)`` (eq. 18) at the recorded steps, shape ``(n_records, n, n)``.

        Entries of pairs outside the formation's graph are computed too (the
        desired distances are defined for every pair); use ``formation.adjacency``
        to select the controlled ones.
        """
        return edge_errors(self.positions, self.formation)

    @property
    def final_errors(self) -> np.ndarray:
        """``xi_ij`` at the final step, shape ``(n_robots, n_robots)``."""
        return edge_errors(self.final_positions, self.formation)

    @property
    def final_max_error(self) -> float:
        return float(self.max_error[-1])

    @property
    def final_mean_error(self) -> float:
        """Mean ``xi_ij`` over the controlled pairs ``i < j`` at the final step."""
        return float(mean_edge_error(self.final_positions, self.formation))

    @property
    def final_body_max_error(self) -> float:
        """Max ``xi_ij`` of the robots' bodies at the final step.

        The same as :attr:`final_max_error` for vehicles whose body is the point the
        law moves (no headings, no velocities recorded); for a unicycle, the error of
        the centres rather than of the look-ahead points.
        """
        if self.headings is None and self.velocities is None:
            return self.final_max_error
        return float(error_stats(self.final_positions, self.formation)["max"])

    def summary(self) -> dict:
        """JSON-ready summary of the run."""
        return {
            "formation": self.formation.name,
            "n_robots": self.n_robots,
            "dim": self.dim,
            **self.params,
            **self.config,
            "n_steps": self.n_steps,
            "tolerance": self.tolerance,
            "window": self.window,
            "status": self.status,
            "converged": self.converged,
            "convergence_step": self.convergence_step,
            "final_max_error": self.final_max_error,
            "final_mean_error": self.final_mean_error,
            "steady_error_mean": self.steady_error[0],
            "steady_error_p95": self.steady_error[1],
            "min_distance": self.min_distance,
            "path_length_mean": float(self.path_length.mean()),
            "n_degenerate": self.n_degenerate,
            "robot_radius": self.formation.robot_radius,
            "n_collisions": self.n_collisions,
            "n_colliding_pairs": self.n_colliding_pairs,
            "first_collision_step": self.first_collision_step,
            "min_clearance": self.min_clearance,
            "n_obstacle_collisions": self.n_obstacle_collisions,
            "min_obstacle_clearance": self.min_obstacle_clearance,
            "n_filter_stops": self.n_filter_stops,
            "n_filter_active": self.n_filter_active,
            "n_filter_relaxed": self.n_filter_relaxed,
            "n_saturated": self.n_saturated,
            "max_waypoint_lag": self.max_waypoint_lag,
            "final_body_max_error": self.final_body_max_error,
            **(
                {}
                if self.tracking_error is None
                else {
                    "tracking_error_mean": float(self.tracking_error.mean()),
                    "tracking_error_final": float(self.tracking_error[-1]),
                    "motion_shape_error_mean": float(self.motion_shape_error.mean()),
                }
            ),
            **{k: _json_number(v) for k, v in failure_columns(self).items()},
            "message": self.message,
            **self.meta,
        }

    # -- persistence --------------------------------------------------------------
    def save(self, path) -> Path:
        """Save to a compressed ``.npz`` file (arrays plus JSON metadata)."""
        path = Path(path)
        header = {
            "method": self.method,
            "config": self.config,
            "tolerance": self.tolerance,
            "params": self.params,
            "window": self.window,
            "stochastic": self.stochastic,
            "min_distance": self.min_distance,
            "n_degenerate": self.n_degenerate,
            "failed": self.failed,
            "meta": self.meta,
            "formation_name": self.formation.name,
            "robot_radius": self.formation.robot_radius,
            "distance_storage": self.formation.distance_storage,
            "scene": {k: getattr(self, k) for k in _SCENE_SCALARS + _VEHICLE_SCALARS},
        }
        template_storage = self.formation.distance_storage == "template"
        extra = {}
        if self.tracking_error is not None:
            extra = {"tracking_error": self.tracking_error, "motion_shape_error": self.motion_shape_error}
        extra.update({k: getattr(self, k) for k in _VEHICLE_ARRAYS if getattr(self, k) is not None})
        np.savez_compressed(
            path,
            header=np.array(json.dumps(header)),
            steps=self.steps,
            positions=self.positions,
            step_sizes=self.step_sizes,
            max_error=self.max_error,
            path_length=self.path_length,
            # template storage: the distances are the template's (not written: O(n) on disk)
            distances=np.zeros((0, 0)) if template_storage else self.formation.distances,
            template=self.formation.template,
            **_graph_arrays(self.formation),
            **extra,
        )
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def load(cls, path) -> Trajectory:
        """Load a trajectory written by :meth:`save`."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                h = json.loads(str(z["header"]))
                template = z["template"]
                formation = Formation(
                    distances=(
                        TemplateDistances(template)
                        if h.get("distance_storage") == "template"
                        else z["distances"]
                    ),
                    template=template,
                    adjacency=(
                        z["adjacency"] if "adjacency" in z else EdgeAdjacency(len(template), z["edges"])
                    ),
                    name=h["formation_name"],
                    robot_radius=h.get("robot_radius", 0.0),
                )
                extra = {
                    k: z[k] for k in ("tracking_error", "motion_shape_error", *_VEHICLE_ARRAYS) if k in z
                }
                return cls(
                    formation=formation,
                    method=h["method"],
                    config=h["config"],
                    steps=z["steps"],
                    positions=z["positions"],
                    step_sizes=z["step_sizes"],
                    max_error=z["max_error"],
                    tolerance=h["tolerance"],
                    params=h["params"],
                    window=h["window"],
                    stochastic=h["stochastic"],
                    min_distance=h["min_distance"],
                    path_length=z["path_length"],
                    n_degenerate=h["n_degenerate"],
                    failed=h["failed"],
                    meta=h["meta"],
                    **h.get("scene", {}),
                    **extra,
                )
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"cannot read trajectory file {str(path)!r}: {exc}") from None

    # -- plotting (matplotlib imported only when called) ---------------------------
    def plot(self, kind: str = "paths", ax=None, **kwargs):
        """Draw the run: ``kind`` is ``"paths"``, ``"final"``, ``"distances"`` or ``"zoom"``.

        Delegates to :mod:`newtonform.plotting.trajectory`; returns the artists.
        """
        from .plotting import trajectory as plotting

        funcs = {
            "paths": plotting.plot_paths,
            "final": plotting.plot_final,
            "distances": plotting.plot_distances,
            "zoom": plotting.plot_distances_zoom,
        }
        if kind not in funcs:
            raise InputError(f"plot kind must be one of {', '.join(funcs)}; got {kind!r}")
        return funcs[kind](self, ax=ax, **kwargs)


@dataclass
class BatchResult:
    """Many trials of one formation, method and step-size setting.

    Attributes
    ----------
    formation, method, config, params, tolerance, window, stochastic : as in :class:`Trajectory`
    steps : ndarray of int, shape (n_records,)
    positions : ndarray, shape (n_trials, n_records, n_robots, dim)
    step_sizes : ndarray, shape (n_trials, n_records, n_robots)
    max_error : ndarray, shape (n_trials, n_steps + 1)
    min_distance : ndarray, shape (n_trials,)
    path_length : ndarray, shape (n_trials, n_robots)
    n_degenerate : ndarray of int, shape (n_trials,)
    failed : ndarray of bool, shape (n_trials,)
    meta : list of dict, one per trial
    tail_positions : ndarray, shape (n_trials, tail + 1, n_robots, dim), or None
        Positions of the last ``tail`` steps and the final one (``simulate_batch(tail=...)``).
    n_collisions, n_colliding_pairs, first_collision_step, n_obstacle_collisions : ndarray of int
    min_obstacle_clearance : ndarray
    n_filter_stops, n_filter_active, last_filter_step, n_filter_relaxed : ndarray of int
        Each of shape (n_trials,), as in :class:`Trajectory` (zeros, -1 or inf by default).
    tracking_error, motion_shape_error : ndarray, shape (n_trials, n_steps + 1), or None
    headings : ndarray, shape (n_trials, n_records, n_robots), or None
        Unicycles only.
    velocities : ndarray, shape (n_trials, n_records, n_robots, dim), or None
        Double integrators only.
    n_saturated : ndarray of int, shape (n_trials,)
    max_waypoint_lag : ndarray, shape (n_trials,)
        As in :class:`Trajectory` (zeros by default).
    """

    formation: Formation
    method: str
    config: dict
    params: dict
    tolerance: float
    steps: np.ndarray
    positions: np.ndarray
    step_sizes: np.ndarray
    max_error: np.ndarray
    min_distance: np.ndarray
    path_length: np.ndarray
    n_degenerate: np.ndarray
    failed: np.ndarray
    meta: list = field(default_factory=list)
    tail_positions: np.ndarray | None = None
    window: int = 100
    stochastic: bool = False
    n_collisions: np.ndarray | None = None
    n_colliding_pairs: np.ndarray | None = None
    first_collision_step: np.ndarray | None = None
    n_obstacle_collisions: np.ndarray | None = None
    min_obstacle_clearance: np.ndarray | None = None
    n_filter_stops: np.ndarray | None = None
    n_filter_active: np.ndarray | None = None
    n_filter_relaxed: np.ndarray | None = None
    last_filter_step: np.ndarray | None = None
    tracking_error: np.ndarray | None = None
    motion_shape_error: np.ndarray | None = None
    headings: np.ndarray | None = None
    velocities: np.ndarray | None = None
    n_saturated: np.ndarray | None = None
    max_waypoint_lag: np.ndarray | None = None

    def __post_init__(self):
        n = self.positions.shape[0]
        if self.n_saturated is None:
            self.n_saturated = np.zeros(n, dtype=np.int64)
        if self.max_waypoint_lag is None:
            self.max_waypoint_lag = np.zeros(n)
        for k in _SCENE_SCALARS:
            if getattr(self, k) is None:
                fill = np.inf if k == "min_obstacle_clearance" else -1 if "step" in k else 0
                setattr(self, k, np.full(n, fill, dtype=float if k == "min_obstacle_clearance" else np.int64))

    @property
    def status(self) -> np.ndarray:
        """Shape ``(n_trials,)``: each trial's status (:func:`classify_status`)."""
        return classify_status(
            self.max_error, self.tolerance, self.window, self.converged, self.failed, self.last_filter_step
        )

    @property
    def min_clearance(self) -> np.ndarray:
        """Closest approach minus ``2 robot_radius``, shape ``(n_trials,)``."""
        return self.min_distance - 2.0 * self.formation.robot_radius

    @property
    def adaptive(self) -> bool:
        """Whether the paper's adaptive step-size rule ran."""
        return self.params.get("step_rule") == "adaptive"

    def __repr__(self) -> str:  # a line, not every array
        rule = (self.params or {}).get("step_rule")
        n_robots, dim = self.positions.shape[2:]
        return (
            f"BatchResult(formation={self.formation.name!r}, method={self.method!r}, "
            f"step_rule={rule!r}, n_trials={self.n_trials}, n_robots={n_robots}, dim={dim}, "
            f"n_steps={self.n_steps}, converged={int(self.converged.sum())}/{self.n_trials})"
        )

    @property
    def n_trials(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_steps(self) -> int:
        return int(self.max_error.shape[1] - 1)

    @property
    def final_positions(self) -> np.ndarray:
        """Shape ``(n_trials, n_robots, dim)``."""
        return self.positions[:, -1]

    @property
    def convergence_step(self) -> np.ndarray:
        """Shape ``(n_trials,)``; -1 where the trial did not converge."""
        if "_convergence_memo" not in self.__dict__:
            return self._convergence_steps()
        if self.__dict__["_convergence_memo"] is None:
            self.__dict__["_convergence_memo"] = self._convergence_steps()
        return self.__dict__["_convergence_memo"].copy()

    def _convergence_steps(self) -> np.ndarray:
        k = convergence_steps(self.max_error, self.tolerance, self.window if self.stochastic else 1)
        return np.where(self.failed, -1, k)

    @contextlib.contextmanager
    def _steps_computed_once(self):
        """Within, ``convergence_step`` (and so ``converged`` and ``status``) is computed once.

        For code that reads them several times and changes none of the batch's arrays or
        settings (:func:`newtonform.metrics.batch_metrics`); outside, every read computes
        them from the arrays as they are.
        """
        if "_convergence_memo" in self.__dict__:  # already inside
            yield self
            return
        self.__dict__["_convergence_memo"] = None
        try:
            yield self
        finally:
            self.__dict__.pop("_convergence_memo", None)

    @property
    def converged(self) -> np.ndarray:
        return self.convergence_step >= 0

    @property
    def final_max_error(self) -> np.ndarray:
        return self.max_error[:, -1]

    @property
    def final_mean_error(self) -> np.ndarray:
        return mean_edge_error(self.final_positions, self.formation)

    def trajectory(self, trial: int) -> Trajectory:
        """Trial ``trial`` as a :class:`Trajectory`."""
        t = int(trial)
        if not 0 <= t < self.n_trials:
            raise InputError(f"trial must be in 0..{self.n_trials - 1}; got {trial!r}")
        return Trajectory(
            formation=self.formation,
            method=self.method,
            config=dict(self.config),
            steps=self.steps,
            positions=self.positions[t],
            step_sizes=self.step_sizes[t],
            max_error=self.max_error[t],
            tolerance=self.tolerance,
            params=dict(self.params),
            window=self.window,
            stochastic=self.stochastic,
            min_distance=float(self.min_distance[t]),
            path_length=self.path_length[t],
            n_degenerate=int(self.n_degenerate[t]),
            failed=bool(self.failed[t]),
            meta=dict(self.meta[t]) if self.meta else {},
            **{k: getattr(self, k)[t].item() for k in _SCENE_SCALARS + _VEHICLE_SCALARS},
            tracking_error=None if self.tracking_error is None else self.tracking_error[t],
            motion_shape_error=None if self.motion_shape_error is None else self.motion_shape_error[t],
            **{k: None if getattr(self, k) is None else getattr(self, k)[t] for k in _VEHICLE_ARRAYS},
        )

    def with_tolerance(self, tolerance: float) -> BatchResult:
        return dataclasses.replace(self, tolerance=float(tolerance))


#: The per-trial scalar statistics of the scene (collisions, obstacles, filter).
_SCENE_SCALARS = (
    "n_collisions",
    "n_colliding_pairs",
    "first_collision_step",
    "n_obstacle_collisions",
    "min_obstacle_clearance",
    "n_filter_stops",
    "n_filter_active",
    "last_filter_step",
    "n_filter_relaxed",
)


def _json_number(v):
    """NaN as None (JSON has no NaN)."""
    return None if isinstance(v, float) and v != v else v


#: The per-trial scalars and the recorded arrays of the vehicle stage.
_VEHICLE_SCALARS = ("n_saturated", "max_waypoint_lag")
_VEHICLE_ARRAYS = ("headings", "velocities")


def _advice(traj: Trajectory) -> str:
    """What to try after a run that did not converge, given what it already used."""
    tips = ["run more steps"]
    rule = (traj.params or {}).get("step_rule")
    if rule is not None and rule != "adaptive":  # a rule that ran and is not the paper's adaptive one
        tips.append('try the adaptive step size (step rule "adaptive")')
    tips.append("another start")
    text = "; " + ", ".join(tips[:-1]) + " or " + tips[-1]
    if traj.method == "newton-pairwise":
        text += " (the paper's method converges only locally, section II)"
    return text
