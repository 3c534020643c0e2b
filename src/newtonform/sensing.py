"""The sensing stage: what robot ``i`` knows of robot ``j`` at step ``k``.

The paper's robots see every other robot's exact current position. The
``standard`` sensing model adds the conditions the paper names as future work,
each an option that is neutral by default and usable alone or with the others:

``delay_steps`` (D)
    Robot ``i`` uses its own current position and ``X_j(k - D)`` of every other
    robot; while ``k < D``, ``X_j(0)``.
``loss_prob`` (p)
    Each ``i <- j`` update is lost with probability ``p`` per step, and robot
    ``i`` keeps the last position of ``j`` it received. At step 0 every update
    arrives (robots start knowing the initial positions); ``p = 1`` means they
    never hear anything new.
``noise_std`` (sigma)
    Robot ``i`` observes ``X_j + n`` with ``n ~ N(0, sigma^2 I)`` drawn per
    observer, observed robot and step (``i -> j`` and ``j -> i`` independent). A
    robot's own position is exact. The noise is part of the update: a lost
    update keeps the last noisy observation.
``range_noise_std``
    The alternative to ``noise_std``: the distance to robot ``j`` is perturbed
    by ``N(0, range_noise_std^2)`` and the bearing is exact.
``sensing_radius`` (R)
    Robot ``i`` uses only the robots within distance ``R`` of it (true current
    distance, ``<= R``); the others contribute nothing that step.

Order within a step: the delayed position is taken, noise is added, the update
arrives or is lost, and range decides whether the pair is used at all.

Random numbers come from the trial's key (:mod:`newtonform._rng`), so a trial's
run never depends on the batch, chunk or worker it runs in. Memory: the
delay history takes ``(D + 1) * n_trials * n_robots * dim`` floats and the
per-observer knowledge ``n_trials * n_robots^2 * dim``.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from . import _rng
from .exceptions import InputError
from .options import Option, Registry, Stage

__all__ = ["Sensing", "SensingState", "SENSING"]


class Sensing(Stage):
    """``standard`` sensing: delays, lost messages, noise and limited range (all off by default).

    Parameters
    ----------
    noise_std, range_noise_std : float, default 0
        Standard deviations of the relative-position and the range noise; at most
        one of them may be positive.
    delay_steps : int, default 0
    loss_prob : float in [0, 1], default 0
    sensing_radius : float > 0, default inf
    """

    kind: ClassVar[str] = "sensing"
    name: ClassVar[str] = "standard"
    options: ClassVar[tuple] = (
        Option(
            "noise_std",
            float,
            0.0,
            "std of the noise on each observed position, per observer, observed robot and step",
            low=0.0,
        ),
        Option(
            "range_noise_std",
            float,
            0.0,
            "std of the noise on each observed distance (bearing exact); instead of noise_std",
            low=0.0,
        ),
        Option("delay_steps", int, 0, "robots use the others' positions of this many steps ago", low=0),
        Option(
            "loss_prob",
            float,
            0.0,
            "probability that an update from one robot to another is lost "
            "in a step (the last one received is kept)",
            low=0.0,
            high=1.0,
        ),
        Option(
            "sensing_radius",
            float,
            math.inf,
            "robots use only the robots within this distance",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
    )

    def __init__(self, **options):
        super().__init__(**options)
        v = self.values
        if v["noise_std"] > 0 and v["range_noise_std"] > 0:
            raise InputError(
                "noise_std and range_noise_std are alternatives (relative-position or range noise); "
                f"got both: {v['noise_std']:g} and {v['range_noise_std']:g}"
            )

    @property
    def is_ideal(self) -> bool:
        """True when every robot sees every other's exact current position (the paper's model)."""
        return self.is_neutral

    @property
    def is_stochastic(self) -> bool:
        """True when observations carry noise, so the max pair error never settles at zero."""
        return self.values["noise_std"] > 0 or self.values["range_noise_std"] > 0

    @property
    def needs_knowledge(self) -> bool:
        """True when each robot's knowledge of the others differs from their current positions."""
        v = self.values
        return self.is_stochastic or v["delay_steps"] > 0 or v["loss_prob"] > 0

    def kernel(self):
        """``(noise_std, range_noise_std, delay_steps, loss_prob, sensing_radius^2)``, or None if ideal."""
        if self.is_ideal:
            return None
        v = self.values
        r = v["sensing_radius"]
        return (
            float(v["noise_std"]),
            float(v["range_noise_std"]),
            int(v["delay_steps"]),
            float(v["loss_prob"]),
            float(r * r) if math.isfinite(r) else math.inf,
        )

    def memory_bytes(self, n_trials: int, n_robots: int, dim: int, n_pairs: int | None = None) -> int:
        """Bytes of sensing state for a batch (delay history and per-observer knowledge).

        ``n_pairs``: the knowledge is held per listed pair (a sparse formation in the
        compiled engine, ``n_pairs`` ordered pairs) instead of for all ``n_robots^2``.
        """
        if self.is_ideal:
            return 0
        d = max(dim, 2)
        hist = (self.values["delay_steps"] + 2) * n_trials * n_robots * d * 8
        pairs = n_robots * n_robots if n_pairs is None else n_pairs
        know = n_trials * pairs * (d * 8 + 1)
        return hist + know

    def start(self, initial_positions: np.ndarray, keys: np.ndarray, adjacency: np.ndarray) -> SensingState:
        """The NumPy reference state of a batch at step 0 (see :class:`SensingState`)."""
        return SensingState(
            self,
            np.array(initial_positions, dtype=float),
            np.asarray(keys, np.uint64),
            np.asarray(adjacency, dtype=bool),
        )


class SensingState:
    """The NumPy reference implementation of :class:`Sensing` for one batch.

    Call :meth:`observe` once per step ``k = 0, 1, ...`` with the step-``k``
    positions ``(n_trials, n_robots, dim)``; it returns ``(observed, visible)``:
    ``observed[t, i, j]`` (``(n_trials, n, n, dim)``, robot ``i``'s knowledge of
    robot ``j``, its own position on the diagonal) and ``visible[t, i, j]``
    (``(n_trials, n, n)`` bool, neighbours in range).
    """

    def __init__(self, sensing: Sensing, x0: np.ndarray, keys: np.ndarray, adjacency: np.ndarray):
        self.s = sensing.values
        self.keys = keys
        self.adjacency = adjacency
        self.x0 = x0
        self.history: list[np.ndarray] = []
        t, n, dim = x0.shape
        self.known = np.broadcast_to(x0[:, None], (t, n, n, dim)).copy()
        #: Every robot's own position at the time stamp of its step-``k`` observations,
        #: ``X_i(k - D)`` (``X_i(0)`` while ``k < D``), ``(n_trials, n, dim)``: set by :meth:`observe`.
        self.stamp = x0

    def observe(self, k: int, x: np.ndarray):
        s = self.s
        t, n, dim = x.shape
        d = s["delay_steps"]
        self.history.append(x.copy())
        if len(self.history) > d + 1:
            self.history.pop(0)
        base = self.history[0] if k >= d else self.x0  # X_j(k - D), or X_j(0) while k < D
        self.stamp = base
        ii = np.arange(n)[None, :, None, None]
        jj = np.arange(n)[None, None, :, None]
        key = self.keys[:, None, None, None]
        meas = np.broadcast_to(base[:, None, :, :], (t, n, n, dim)).copy()
        if s["noise_std"] > 0:
            cc = np.arange(dim)[None, None, None, :]
            meas += s["noise_std"] * _rng.normal(key, k, ii, jj, cc)
        elif s["range_noise_std"] > 0:
            rel = meas - x[:, :, None, :]
            r = np.sqrt(np.einsum("tijk,tijk->tij", rel, rel))
            eps = (
                s["range_noise_std"]
                * _rng.normal_pair(_rng.bits(key[..., 0], k, ii[..., 0], jj[..., 0], _rng.STREAM_RANGE))[0]
            )
            scale = np.where(r > 0, (r + eps) / np.where(r > 0, r, 1.0), 1.0)
            meas = x[:, :, None, :] + scale[..., None] * rel
        if s["loss_prob"] > 0 and k > 0:
            got = _rng.uniform(key[..., 0], k, ii[..., 0], jj[..., 0], _rng.STREAM_LOSS) >= s["loss_prob"]
            self.known = np.where(got[..., None], meas, self.known)
        else:
            self.known = meas
        idx = np.arange(n)
        self.known[:, idx, idx] = x  # a robot's own position is exact
        visible = np.broadcast_to(self.adjacency[None], (t, n, n)).copy()
        r = s["sensing_radius"]
        if math.isfinite(r):
            diff = x[:, :, None, :] - x[:, None, :, :]
            visible &= np.einsum("tijk,tijk->tij", diff, diff) <= r * r
        return self.known, visible


#: The registered sensing models.
SENSING = Registry("sensing", default="standard")
SENSING.register(Sensing)
