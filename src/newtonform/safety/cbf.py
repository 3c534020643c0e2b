"""``cbf``: the barrier-QP safety filter as a pipeline stage.

Each step, between the law (and the path's tracking term) and the vehicles, the moves of
the whole batch go through :func:`newtonform.safety.qp.filter_moves` (compiled): for
each trial, the moves closest to the nominal ones such that every pair keeps
``D_s = 2 robot_radius + margin`` between centres and every robot ``robot_radius +
margin`` from every obstacle and wall, with ``h(k + 1) >= (1 - gamma) h(k)``
(``docs/safety.md``; other class-K functions, per-family gains and the velocity form
through ``class_k``, ``obstacle_gain``, ``wall_gain`` and ``barrier_dt``). A QP that
Hildreth's sweeps do not finish is solved exactly; an infeasible one (robots that
already overlap) is relaxed minimally (``infeasible="relax"``, the default) or stops the
trial for that step (``infeasible="stop"``: every robot's move is zero, or only the
failing robot's with ``qp="robot"``). The simulation counts the stopped steps
(``n_filter_stops``), the relaxed ones (``n_filter_relaxed``) and the steps in which
the filter changed a move (``n_filter_active``).

``kernel()`` is None: the compiled engine has no filter slot yet, so a simulation with
``cbf`` runs the NumPy step loop, with the compiled law step and this compiled filter
each step. numba is imported only when the filter first runs.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..options import Option
from .scene import SCENE_OPTIONS, SceneStage

__all__ = ["CbfFilter", "DEFAULT_MARGIN"]

#: Default extra distance between robots (and to obstacles): it absorbs the solver's
#: tolerance, so that no pair ends up a rounding error below ``2 robot_radius``.
DEFAULT_MARGIN = 1e-3

#: A filtered move counts as changed when it differs from the nominal one by more than
#: this fraction of the robot's step size.
CHANGED_RTOL = 1e-9


class CbfFilter(SceneStage):
    """``cbf``: the discrete-time barrier QP filter (``docs/safety.md``).

    Parameters
    ----------
    margin : float >= 0, default 1e-3
    gamma : float in (0, 1], default 0.5
    qp : {"trial", "robot"}, default "trial"
        One QP over all robots of a trial, or one per robot (the decentralized variant).
    class_k : {"linear", "cubic", "power"}, default "linear"
    class_k_exponent : float, optional
        The exponent of ``power``.
    obstacle_gain, wall_gain : float, optional
        Gains of the obstacle and wall rows (default ``gamma``).
    barrier_dt : float, optional
        Velocity form: gains per second, time step ``barrier_dt`` seconds.
    infeasible : {"relax", "stop"}, default "relax"
    speed_polytope : {"outer", "inner", "rps"}, default "outer"
    n_faces : int, optional
        Faces of the speed polytope (default 8 in 2-D, 26 in 3-D).
    max_sweeps : int, default 10000
    **options
        The scene options too: ``robot_radius``, ``world``, ``path``, ...
        (:mod:`newtonform.safety.scene`).
    """

    name: ClassVar[str] = "cbf"
    options: ClassVar[tuple] = (
        *SCENE_OPTIONS,
        Option(
            "projected",
            bool,
            False,
            "cbf: keep the bodies apart, not the points the law drives: with a look-ahead vehicle "
            "(unicycle) points 2 (robot_radius + look_ahead) + margin apart and robot_radius + "
            "look_ahead from obstacles and walls (rps's unicycle barrier on projected points)",
        ),
        Option(
            "margin",
            float,
            DEFAULT_MARGIN,
            "cbf: extra distance kept between robots (centres 2 robot_radius + margin apart) "
            "and to obstacles",
            low=0.0,
        ),
        Option(
            "gamma",
            float,
            0.5,
            "cbf: gain of the pair rows; linear per step: in (0, 1], h(k + 1) >= (1 - gamma) h(k)",
            low=0.0,
            low_open=True,
        ),
        Option(
            "class_k",
            str,
            "linear",
            "cbf: class-K function of the rows, alpha(h) = gain h^e (e = 1, 3 or class_k_exponent)",
            choices=("linear", "cubic", "power"),
        ),
        Option("class_k_exponent", float, None, "cbf: exponent e of class_k=power", low=0.0, low_open=True),
        Option(
            "obstacle_gain",
            float,
            None,
            "cbf: gain of the obstacle rows (default gamma)",
            low=0.0,
            low_open=True,
        ),
        Option(
            "wall_gain", float, None, "cbf: gain of the wall rows (default gamma)", low=0.0, low_open=True
        ),
        Option(
            "barrier_dt",
            float,
            None,
            "cbf: velocity form: gains per second, rows on velocities u / barrier_dt (time step in s)",
            low=0.0,
            low_open=True,
        ),
        Option(
            "infeasible",
            str,
            "relax",
            "cbf: an infeasible QP relaxes its violated rows minimally (relax) or stops the trial (stop)",
            choices=("relax", "stop"),
        ),
        Option(
            "qp",
            str,
            "trial",
            "cbf: one QP over every robot of a trial, or one QP per robot",
            choices=("trial", "robot"),
        ),
        Option(
            "speed_polytope",
            str,
            "outer",
            "cbf: speed polytope with faces at the step size (outer) or vertices on it (inner)",
            choices=("outer", "inner", "rps"),
        ),
        Option(
            "n_faces",
            int,
            None,
            "cbf: faces of the speed polytope (default 8 in 2-D, 26 in 3-D)",
            low=3,
            high=1000,
        ),
        Option("max_sweeps", int, 10_000, "cbf: cap on the QP solver's sweeps per step", low=1),
    )

    def __init__(self, **values):
        super().__init__(**values)
        v = self.values
        from ..exceptions import InputError

        if v["class_k"] == "linear" and v["barrier_dt"] is None and v["gamma"] > 1.0:
            raise InputError(
                "cbf: gamma must be in (0, 1] for the linear per-step barrier "
                "(h(k + 1) >= (1 - gamma) h(k)). "
                f"Got {v['gamma']!r}; other gains need class_k cubic/power or barrier_dt."
            )
        if (v["class_k"] == "power") != (v["class_k_exponent"] is not None):
            raise InputError(
                "cbf: class_k_exponent goes with class_k=power, and class_k=power needs it. "
                f"Got class_k={v['class_k']!r}, class_k_exponent={v['class_k_exponent']!r}."
            )

    def kernel(self):
        """None: the compiled engine has no filter slot (the NumPy loop runs, module docstring)."""
        return None

    def filter_status(self, positions, moves, step_sizes, *, robot_radius=None, world=None, look_ahead=0.0):
        """Filter the moves of a batch.

        Parameters
        ----------
        positions, moves : (n_trials, n_robots, dim)
        step_sizes : (n_trials, n_robots)
        robot_radius : float, optional
            Default the ``robot_radius`` option (0 when unset).
        world : World, optional
            Default the ``world`` option's.
        look_ahead : float, default 0
            How far ahead of its body's centre each position is (the vehicle's look-ahead
            point). With the ``projected`` option the rows keep discs of radius
            ``robot_radius + look_ahead`` around the positions apart, so that the bodies,
            within ``look_ahead`` of them, keep ``2 robot_radius + margin`` apart.

        Returns
        -------
        moves : (n_trials, n_robots, dim)
            Zero for the robots the fallback stopped.
        status : (n_trials,) int64
            :class:`newtonform.safety.FilterStatus` codes; RELAXED: moved with relaxed
            rows; INFEASIBLE, INVALID: stopped.
        """
        from .qp import filter_moves

        v = self.values
        r = robot_radius if robot_radius is not None else (v["robot_radius"] or 0.0)
        if v["projected"]:
            r += look_ahead
        out, status = filter_moves(
            positions,
            moves,
            step_sizes,
            robot_radius=r,
            margin=v["margin"],
            gamma=v["gamma"],
            world=world if world is not None else self.world,
            speed=v["speed_polytope"],
            n_faces=v["n_faces"],
            decentralized=v["qp"] == "robot",
            max_sweeps=v["max_sweeps"],
            class_k=v["class_k"],
            class_k_exponent=v["class_k_exponent"],
            obstacle_gain=v["obstacle_gain"],
            wall_gain=v["wall_gain"],
            dt=v["barrier_dt"],
            relax=v["infeasible"] == "relax",
        )
        return out, status

    def filter(self, positions: np.ndarray, moves: np.ndarray, step_sizes: np.ndarray) -> np.ndarray:
        """The filtered moves ``(n_trials, n_robots, dim)`` (:meth:`filter_status` without the status)."""
        return self.filter_status(positions, moves, step_sizes)[0]
