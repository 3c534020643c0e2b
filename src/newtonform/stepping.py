"""One step of a pipeline in NumPy, and the state a run carries from step to step.

:class:`Stepper` holds what lives between steps (the step counter ``k``, the step
sizes ``lambda_i(k)``, the sensing state: delay history and last-known positions)
and runs step ``k`` in two halves:

1. :meth:`Stepper.sense`: sensing, then the law, from the step-``k`` positions;
2. :meth:`Stepper.move`: the reference path's tracking term, the safety filter,
   the step rule and the schedule, giving each robot's move.

The vehicle, which turns the moves into the robots' next positions, is left to the
caller: :func:`newtonform.simulate` applies the pipeline's vehicle model, and
:class:`newtonform.stream.FormationController` hands the waypoints (positions plus
moves) to real robots or another simulator and takes their measured positions back.

Shapes: positions ``(n_trials, n_robots, dim)``, step sizes ``(n_trials, n_robots)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Stepper", "Sensed", "Move", "true_stats"]

#: The filter's status of a relaxed QP (:data:`newtonform.safety.RELAXED`; kept literal: no numba here).
_RELAXED = 4

#: A filtered move counts as changed when it differs from the nominal move by more than
#: this fraction of the robot's step size (``n_filter_active``).
_CHANGED_RTOL = 1e-9


@dataclass(frozen=True)
class Sensed:
    """The first half of a step: the law's output and the true errors at step ``k``.

    Attributes
    ----------
    law : newtonform.laws.base.StepOutput
        The law's moves ``(n_trials, n_robots, dim)`` and per-robot errors.
    max_error : ndarray, shape (n_trials,)
        Max pair error of the true positions over the controlled pairs.
    min_distance : ndarray, shape (n_trials,)
        Smallest distance between two robots (true positions).
    """

    law: object
    max_error: np.ndarray
    min_distance: np.ndarray


@dataclass(frozen=True)
class Move:
    """The second half of a step: the moves the vehicles are asked for.

    Attributes
    ----------
    displacement : ndarray, shape (n_trials, n_robots, dim)
        Each robot's move (waypoint minus position); zero for robots the schedule
        holds still and for trials whose moves were not finite.
    failed : ndarray of bool, shape (n_trials,)
        Trials whose moves were not finite (zeroed).
    stopped : ndarray of bool, shape (n_trials,)
        Trials whose safety filter stopped (status INFEASIBLE, MAX_ITER or INVALID);
        False without a filter status.
    changed : ndarray of bool, shape (n_trials,)
        Trials where the filter changed some move by more than ``1e-9 lambda_i``.
    relaxed : ndarray of bool, shape (n_trials,), or None
        Trials whose filter relaxed infeasible rows and moved (status RELAXED).
    """

    displacement: np.ndarray
    failed: np.ndarray
    stopped: np.ndarray
    changed: np.ndarray
    relaxed: np.ndarray | None = None


class Stepper:
    """Steps of a pipeline over a batch of trials, in NumPy (see the module docstring).

    Parameters
    ----------
    pipe : newtonform.pipeline.Pipeline
    formation : Formation
        The formation (with the run's robot radius).
    positions : ndarray, shape (n_trials, n_robots, dim)
        The step-0 positions (they start the sensing state).
    step_sizes : ndarray, shape (n_trials, n_robots)
        ``lambda_i(0)``.
    keys : ndarray of uint64, shape (n_trials,)
        The trials' random keys (:func:`newtonform._rng.trial_keys`).
    world : World, optional
        Obstacles the safety filter keeps the robots out of.
    reference : ndarray, shape (n_steps + 1, dim), optional
        Reference points of a moving formation (the safety stage's path).
    tracking_gain : float
        Gain of the path's tracking term.

    Attributes
    ----------
    k : int
        The step the next :meth:`sense` runs.
    step_sizes : ndarray, shape (n_trials, n_robots)
        ``lambda_i(k)``.
    """

    def __init__(
        self,
        pipe,
        formation,
        positions: np.ndarray,
        step_sizes: np.ndarray,
        keys: np.ndarray,
        *,
        world=None,
        reference: np.ndarray | None = None,
        tracking_gain: float = 0.0,
    ):
        self.pipe = pipe
        self.formation = formation
        self.world = world
        self.reference = reference
        self.tracking_gain = tracking_gain
        self.keys = keys
        self.k = 0
        self.step_sizes = step_sizes
        self._filter_status = getattr(pipe.safety, "filter_status", None)
        # how far ahead of its body the point a vehicle's law drives lies (0: the body itself)
        self._look_ahead = float(getattr(pipe.vehicle, "look_ahead", 0.0) or 0.0)
        self._filtering = pipe.safety.name != "none"
        self._sensed = (
            None if pipe.sensing.is_ideal else pipe.sensing.start(positions, keys, formation.adjacency)
        )

    def sense(self, x: np.ndarray) -> Sensed:
        """Sensing and the law at step ``k`` from the positions ``x`` ``(n_trials, n_robots, dim)``.

        Call it once per step, before :meth:`move`: the sensing state advances.
        """
        observed = visible = own = None
        if self._sensed is not None:
            observed, visible = self._sensed.observe(self.k, x)
            own = self._sensed.stamp  # each robot's own position at its observations' time stamp
        out = self.pipe.law.step(x, self.step_sizes, observed=observed, visible=visible, own=own)
        if self._sensed is None:
            return Sensed(out, out.max_error.max(axis=1), out.min_distance)
        err, dmin = true_stats(x, self.formation)
        return Sensed(out, err, dmin)

    def move(self, x: np.ndarray, sensed: Sensed) -> Move:
        """The moves of step ``k`` (tracking, safety, step rule, schedule); then ``k += 1``.

        ``x`` are the positions given to :meth:`sense`. Updates :attr:`step_sizes` to
        ``lambda_i(k + 1)``.
        """
        pipe, k, lam = self.pipe, self.k, self.step_sizes
        out = sensed.law
        n_trials = x.shape[0]
        nominal = out.displacement
        if self.reference is not None:
            from .reference import tracking_moves

            ref = self.reference
            nominal = tracking_moves(nominal, x, lam, ref[k], ref[k + 1], self.tracking_gain)
        stopped = np.zeros(n_trials, dtype=bool)
        changed = np.zeros(n_trials, dtype=bool)
        relaxed = np.zeros(n_trials, dtype=bool)
        if not self._filtering:
            disp = nominal
        elif self._filter_status is not None:
            disp, status = self._filter_status(
                x,
                nominal,
                lam,
                robot_radius=self.formation.robot_radius,
                world=self.world,
                look_ahead=self._look_ahead,
            )
            relaxed = status == _RELAXED
            stopped = (status != 0) & ~relaxed
            changed = (np.abs(disp - nominal).max(axis=2) > _CHANGED_RTOL * lam).any(axis=1)
        else:
            disp = pipe.safety.filter(x, nominal, lam)
        bad = ~np.isfinite(disp).all(axis=(1, 2))
        if bad.any():
            disp[bad] = 0.0
        new_lam = pipe.step_rule.update(lam, out.max_error)
        if not pipe.schedule.is_synchronous:
            active = pipe.schedule.active(k, self.keys, self.formation.n_robots)
            disp = np.where(active[..., None], disp, 0.0)
            new_lam = np.where(active, new_lam, lam)
        self.step_sizes = new_lam
        self.k = k + 1
        return Move(disp, bad, stopped, changed, relaxed)


def true_stats(x: np.ndarray, formation) -> tuple[np.ndarray, np.ndarray]:
    """Max pair error over the controlled pairs and min distance of the positions ``x``.

    Parameters
    ----------
    x : ndarray, shape (n_trials, n_robots, dim)
    formation : Formation

    Returns
    -------
    max_error, min_distance : ndarray, shape (n_trials,)
    """
    from .metrics import pair_distances

    d = pair_distances(x)
    n = formation.n_robots
    err = np.abs(d - np.asarray(formation.distances))
    err = np.where(formation.adjacency[None], err, 0.0).max(axis=(1, 2))
    off = ~np.eye(n, dtype=bool)
    return err, d[:, off].min(axis=1)
