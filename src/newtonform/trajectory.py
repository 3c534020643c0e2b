"""Simulation results: one trial (:class:`Trajectory`) or a batch (:class:`BatchResult`).

Convergence is defined on the maximum pair error ``max_ij xi_ij(k)`` over the
formation's controlled pairs (eq. 18), from the true positions: a run has
converged when that maximum is below ``tolerance`` at the final step, and its
convergence step is the first step ``K`` from which it stays below
``tolerance`` to the end. Where the error need not settle, with sensing noise
(it never settles at zero) or a moving target (a reference path: the formation
is chased along and its error can swing to the end), a run converges only if it
stays below ``tolerance`` for the whole of the last ``window`` steps
(``K <= n_steps - window + 1``; :attr:`Trajectory.convergence_window`). The default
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
import zipfile
import zlib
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


def _convergence_window(res) -> int:
    """``res.window`` where the error need not settle (noise, a moving target), else 1."""
    return int(res.window) if (res.stochastic or res.moving) else 1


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
        Final steps of the steady-state statistics (and of the window rule of
        convergence, see :attr:`convergence_window`).
    stochastic : bool
        Whether the observations were noisy (see the module docstring).
    moving : bool
        Whether the formation followed a reference path (see the module docstring).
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
    moving: bool = False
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

        With noisy observations or a moving target, None unless that step is at most
        ``n_steps - window + 1`` (below tolerance for the whole last window).
        """
        k = int(convergence_steps(self.max_error, self.tolerance, self.convergence_window))
        return None if k < 0 else k

    @property
    def convergence_window(self) -> int:
        """Final steps that must all be below tolerance for the run to converge.

        ``window`` with noisy observations or a moving target (the window rule), else 1
        (below tolerance from some step to the end).
        """
        return _convergence_window(self)

    @property
    def adaptive(self) -> bool:
        """Whether the paper's adaptive step-size rule ran."""
        return self.params.get("step_rule") == "adaptive"

    # -- physical time (``simulate(..., time_step=dt)``) ---------------------------------
    @property
    def time_step(self) -> float | None:
        """The time of one step (``simulate``'s ``time_step``, or the vehicle's), or None."""
        dt = (self.params or {}).get("time_step")
        return None if dt is None else float(dt)

    def _dt(self, what: str) -> float:
        dt = self.time_step
        if dt is None:
            raise InputError(f"Trajectory.{what} needs a time step: simulate with time_step=dt")
        return dt

    @property
    def times(self) -> np.ndarray:
        """The recorded steps' times, ``steps * time_step``, shape ``(n_records,)``."""
        return self.steps * self._dt("times")

    @property
    def speeds(self) -> np.ndarray:
        """Each robot's mean speed between consecutive records, shape ``(n_records - 1, n_robots)``.

        ``|positions[r + 1] - positions[r]| / (times[r + 1] - times[r])``: length per time
        (m/s with metres and seconds); with ``record_every == 1`` each step's speed.
        """
        dt = self._dt("speeds")
        moved = np.sqrt(((self.positions[1:] - self.positions[:-1]) ** 2).sum(axis=-1))
        return moved / (np.diff(self.steps) * dt)[:, None]

    @property
    def convergence_time(self) -> float | None:
        """:attr:`convergence_step` times the time step, or None (not converged)."""
        dt = self._dt("convergence_time")
        k = self.convergence_step
        return None if k is None else k * dt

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
        below_at_end = self.final_max_error < self.tolerance
        window_failed = status not in ("converged", "failed") and self.convergence_window > 1
        if window_failed and (below_at_end or (self.stochastic and status in ("not_converged", "stalled"))):
            return _window_message(self)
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
        """Save to a compressed ``.npz`` file (arrays plus JSON metadata); returns its path.

        ``.npz`` is appended to a name without it. Written whole or not at all
        (:func:`newtonform._atomic.atomic_path`).
        """
        from ._atomic import atomic_path

        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        header = {
            "method": self.method,
            "config": self.config,
            "tolerance": self.tolerance,
            "params": self.params,
            "window": self.window,
            "stochastic": self.stochastic,
            "moving": self.moving,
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
        arrays = dict(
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
        with atomic_path(path) as tmp:
            np.savez_compressed(tmp, **arrays)
        return path

    @classmethod
    def load(cls, path) -> Trajectory:
        """Load a trajectory written by :meth:`save`.

        Raises
        ------
        InputError
            Naming the file and what is wrong with it: missing, empty, not a ``.npz``
            archive, damaged (truncated, altered bytes, a missing or malformed array),
            or holding positions that are not finite or do not fit its formation.
        """
        path = Path(path)
        where = f"trajectory file {str(path)!r}"
        _check_archive(path, where)
        try:
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:  # fh closed on any error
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
                traj = cls(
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
                    # files written before the field: a path leaves its tracking error
                    moving=h.get("moving", "tracking_error" in z),
                    min_distance=h["min_distance"],
                    path_length=z["path_length"],
                    n_degenerate=h["n_degenerate"],
                    failed=h["failed"],
                    meta=h["meta"],
                    **h.get("scene", {}),
                    **extra,
                )
        except InputError as exc:
            raise InputError(f"{where} is damaged: {exc}") from None
        except FileNotFoundError:
            raise InputError(f"cannot read {where}: it does not exist") from None
        except PermissionError as exc:
            raise InputError(f"cannot read {where}: {exc.strerror}") from None
        except _DAMAGE_ERRORS as exc:
            raise InputError(f"{where} is damaged (truncated or altered): {_damage(exc)}") from None
        _check_loaded(traj, where)
        return traj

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
    formation, method, config, params, tolerance, window, stochastic, moving : as in :class:`Trajectory`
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
    moving: bool = False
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

    @property
    def time_step(self) -> float | None:
        """The time of one step (``simulate_batch``'s ``time_step``, or the vehicle's), or None."""
        dt = (self.params or {}).get("time_step")
        return None if dt is None else float(dt)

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
        k = convergence_steps(self.max_error, self.tolerance, self.convergence_window)
        return np.where(self.failed, -1, k)

    @property
    def convergence_window(self) -> int:
        """As :attr:`Trajectory.convergence_window`, the same for every trial."""
        return _convergence_window(self)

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
            moving=self.moving,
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


def _window_message(traj: Trajectory) -> str:
    """The message of a run that failed the window rule (noisy observations, moving target)."""
    w = traj.max_error[-int(traj.window) :]
    mean, p95 = traj.steady_error
    worst = float(np.max(w))
    n_over = int(np.count_nonzero(~(w < traj.tolerance)))
    why = "noisy observations" if traj.stochastic else "a moving target"
    floor = " (the noise floor)" if traj.stochastic else ""
    todo = (
        "run more steps, lower the noise or raise the tolerance"
        if traj.stochastic
        else "run more steps (past the end of the path), slow the path (formation speed) or raise "
        "the tolerance"
    )
    return (
        f"not converged: with {why} the max pair error must stay below {traj.tolerance:g} for the "
        f"whole last {w.shape[0]} steps; over them its mean is {mean:.3g}, its 95th percentile "
        f"{p95:.3g}{floor} and its maximum {worst:.3g} >= {traj.tolerance:g} "
        f"({n_over} of the {w.shape[0]} steps at or above the tolerance); {todo}"
    )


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


#: What reading a damaged ``.npz`` archive raises (a truncated zip, a bad CRC, a mangled header).
_DAMAGE_ERRORS = (
    OSError,
    KeyError,
    ValueError,
    TypeError,
    AttributeError,
    EOFError,
    zipfile.BadZipFile,
    zlib.error,
)

#: The first bytes of a zip archive (what ``numpy.savez`` writes).
_ZIP_MAGIC = b"PK\x03\x04"


def _check_archive(path: Path, where: str) -> None:
    """Refuse a file that cannot be a ``.npz`` archive before NumPy reads it (it would try pickle)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(_ZIP_MAGIC))
    except FileNotFoundError:
        raise InputError(f"cannot read {where}: it does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{where} is a directory, not a saved trajectory") from None
    except OSError as exc:
        raise InputError(f"cannot read {where}: {exc.strerror or exc}") from None
    if not head:
        raise InputError(f"{where} is empty (0 bytes); write it again with 'newtonform simulate'")
    if head != _ZIP_MAGIC:
        raise InputError(
            f"{where} is not a saved trajectory: it does not start like a .npz (zip) archive "
            "(damaged, or another kind of file)"
        )


def _damage(exc: BaseException) -> str:
    """A short description of what reading a damaged archive raised."""
    if isinstance(exc, KeyError):
        return f"no array or field {exc.args[0]!r}" if exc.args else "an array or field is missing"
    if isinstance(exc, EOFError):
        return "it ends early"
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def _check_loaded(traj: Trajectory, where: str) -> None:
    """Refuse a loaded trajectory whose arrays do not fit together or hold non-finite positions."""
    pos = np.asarray(traj.positions)
    if pos.ndim != 3 or pos.shape[0] < 1:
        raise InputError(
            f"{where} is damaged: positions of shape {pos.shape}, expected (records, robots, dim)"
        )
    if pos.shape[1:] != np.shape(traj.formation.template):
        raise InputError(
            f"{where} is damaged: positions of {pos.shape[1]} robot(s) in {pos.shape[2]}-D for a formation "
            f"of {traj.formation.n_robots} in {traj.formation.dim}-D"
        )
    if np.shape(traj.steps) != (pos.shape[0],):
        raise InputError(
            f"{where} is damaged: {np.size(traj.steps)} recorded step number(s) for {pos.shape[0]} records"
        )
    if not np.issubdtype(pos.dtype, np.floating) and not np.issubdtype(pos.dtype, np.integer):
        raise InputError(f"{where} is damaged: positions of type {pos.dtype}, expected numbers")
    bad = ~np.isfinite(pos)
    if bad.any():
        r, i, _ = np.argwhere(bad)[0]
        raise InputError(
            f"{where} is damaged: {int(bad.any(axis=2).sum())} position(s) are not finite (NaN or infinite), "
            f"the first of robot {int(i)} at step {int(np.asarray(traj.steps)[r])}"
        )
