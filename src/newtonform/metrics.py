"""Metrics of formation runs, as plain functions of arrays, trajectories or batches.

Every function accepts leading batch axes: positions ``(..., n_robots, dim)``,
histories ``(..., n_steps + 1, n_robots, dim)``.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np

from ._tolerances import FINE_TOLERANCE
from .exceptions import InputError
from .formation import Formation

__all__ = [
    "pair_distances",
    "pair_errors",
    "controlled_pair_distances",
    "controlled_pair_errors",
    "error_stats",
    "convergence_steps",
    "edge_errors",
    "mean_edge_error",
    "steady_state_error",
    "oscillation_amplitude",
    "shape_error",
    "fit_template",
    "path_lengths",
    "closest_approach",
    "contact_pairs",
    "contact_counts",
    "final_window",
    "failure_classes",
    "alignment_columns",
    "failure_columns",
    "batch_metrics",
    "trajectory_metrics",
    "METRIC_COLUMNS",
    "SCENE_METRICS",
    "VEHICLE_METRICS",
    "FAILURE_CLASSES",
    "FAILURE_METRICS",
    "FINE_TOLERANCE",
    "MOTION_FRACTION",
    "LIMIT_STEP_TOL",
    "OSCILLATION_NET_FRACTION",
]

#: The per-trial metric columns of :func:`batch_metrics`, in order.
METRIC_COLUMNS = (
    "converged",
    "convergence_step",
    "final_max_error",
    "final_mean_error",
    "final_rms_error",
    "oscillation",
    "shape_error",
    "path_length_mean",
    "path_length_max",
    "steady_error_mean",
    "steady_error_p95",
    "min_distance",
    "n_degenerate",
    "failed",
    "status",
    "n_collisions",
    "n_colliding_pairs",
    "first_collision_step",
    "min_clearance",
    "n_obstacle_collisions",
    "min_obstacle_clearance",
    "n_filter_stops",
    "n_filter_active",
    "n_filter_relaxed",
    "tracking_error_mean",
    "tracking_error_final",
    "motion_shape_error_mean",
    "n_saturated",
    "max_waypoint_lag",
    "final_body_max_error",
    "failure_class",
    "fine_convergence_step",
    "physical_limit",
    "steps_over_limit",
    "procrustes_residual",
    "procrustes_residual_reflected",
    "mirrored",
)

#: Why a run ended where it did: the ``failure_class`` column, a refinement of ``status``
#: (:func:`newtonform.trajectory.classify_status`). ``stalled`` runs split into
#: ``local-minimum``, ``oscillation`` and ``drift`` by how the robots moved over the
#: final window (:func:`failure_classes`); every other status maps to one class.
FAILURE_CLASSES = {
    "none": "status converged: the max pair error ended below the tolerance",
    "still-moving": "status not_converged: the max pair error was still falling (by at least "
    "STALL_FRACTION * tolerance over the final window) when the steps ran out",
    "local-minimum": "stalled, and the configuration has stopped: no robot gets MOTION_FRACTION * window "
    "* lambda away from where it was at the start of the final window (it may still jitter in place)",
    "oscillation": "stalled, and the robots go back and forth: some robot gets that far, and the largest "
    "net displacement over the window is below OSCILLATION_NET_FRACTION times the largest distance "
    "travelled",
    "drift": "stalled, and the robots move mostly one way without reducing the error (a rigid drift "
    "or rotation of a wrong configuration)",
    "deadlock": "status deadlock: stuck while the safety filter holds the robots back",
    "failed": "status failed: a non-finite move froze the trial",
}

#: Motion threshold of :func:`failure_classes`, as a fraction of ``window * lambda``
#: (the distance a robot moving at full speed covers in the window).
MOTION_FRACTION = 0.05

#: Accuracy of the ``physical_limit`` column in steps: the 2-D branch and bound stops
#: when it cannot improve by more than ``LIMIT_STEP_TOL * lambda`` length units (certified;
#: :func:`newtonform.alignment.minimax_placement`). On the paper triangle's starts 1/100
#: step takes 597 enclosing circles per start, the function's default ``1e-6`` length
#: units 5031.
LIMIT_STEP_TOL = 0.01

#: :func:`failure_classes`: a stalled run whose largest net displacement is below this
#: fraction of its largest distance travelled goes back and forth (an oscillation).
OSCILLATION_NET_FRACTION = 0.5

#: What the scene columns of :data:`METRIC_COLUMNS` mean (``docs/safety.md``). A contact
#: is a pair of robots closer than ``2 robot_radius`` (a robot closer than
#: ``robot_radius`` to an obstacle) at one of the steps ``0..n_steps``.
SCENE_METRICS = {
    "status": "converged, deadlock, stalled, not_converged or failed (trajectory.STATUS_MESSAGES)",
    "n_collisions": "(step, pair) contacts: pairs closer than 2 robot_radius, summed over the steps",
    "n_colliding_pairs": "distinct pairs that were in contact at some step",
    "first_collision_step": "first step with a robot-robot or robot-obstacle contact, -1 if none",
    "min_clearance": "smallest pair distance over the run minus 2 robot_radius (negative: overlap)",
    "n_obstacle_collisions": "(step, robot) contacts with an obstacle: signed distance < robot_radius",
    "min_obstacle_clearance": "smallest signed distance to an obstacle minus robot_radius (inf: no world)",
    "n_filter_stops": "steps in which the safety filter's QP failed and the robots were stopped",
    "n_filter_active": "steps in which the safety filter changed some robot's move",
    "n_filter_relaxed": "steps in which the safety filter relaxed the violated rows of an infeasible QP",
    "tracking_error_mean": "mean over the steps of ||centroid - reference point|| (NaN without a path)",
    "tracking_error_final": "||centroid - reference point|| at the last step (NaN without a path)",
    "motion_shape_error_mean": "mean over the steps of the Procrustes shape error (NaN without a path)",
}

#: What the vehicle columns of :data:`METRIC_COLUMNS` mean (``docs/vehicles.md``).
VEHICLE_METRICS = {
    "n_saturated": "(step, robot) vehicle commands cut by the vehicle's speed, turn, wheel or acceleration "
    "limits",
    "max_waypoint_lag": "largest distance between a robot's controlled point and its waypoint after a step "
    "(0 for single integrators)",
    "final_body_max_error": "max pair error of the robots' bodies (unicycle centres) at the final step",
}

#: What the failure and alignment columns of :data:`METRIC_COLUMNS` mean (``docs/safety.md``).
FAILURE_METRICS = {
    "failure_class": "none, still-moving, local-minimum, oscillation, drift, deadlock or failed "
    "(FAILURE_CLASSES)",
    "fine_convergence_step": "first step from which the max pair error stays below FINE_TOLERANCE = 1e-6 "
    "(with the window rule of convergence_step), -1 if never",
    "physical_limit": "min over placements of the template (rotation, reflection, translation) of the "
    "largest distance a robot must travel from its start, divided by the initial lambda (steps; 2-D: "
    "within LIMIT_STEP_TOL = 0.01 steps)",
    "steps_over_limit": "convergence_step / physical_limit (NaN if not converged or the limit is 0)",
    "procrustes_residual": "RMS distance of the final positions to the template after the best rotation "
    "and translation",
    "procrustes_residual_reflected": "the same with reflections allowed (equals shape_error)",
    "mirrored": "procrustes_residual exceeds procrustes_residual_reflected by more than 1e-6: the "
    "formation is closer to the template's mirror image",
}


def pair_distances(positions: np.ndarray) -> np.ndarray:
    """``||X_i - X_j||`` for positions ``(..., n, dim)`` -> ``(..., n, n)``.

    Summed coordinate by coordinate, so the largest temporary is ``(..., n, n)``,
    not ``(..., n, n, dim)``.
    """
    positions = np.asarray(positions, dtype=float)
    sq = np.zeros(positions.shape[:-1] + positions.shape[-2:-1])
    for k in range(positions.shape[-1]):
        c = positions[..., :, None, k] - positions[..., None, :, k]
        c *= c
        sq += c
    return np.sqrt(sq, out=sq)


def edge_errors(positions: np.ndarray, formation: Formation) -> np.ndarray:
    """Pair errors ``xi_ij`` (eq. 18) for positions ``(..., n, dim)`` -> ``(..., n, n)``."""
    delta = pair_distances(positions)
    delta -= formation.distances
    return np.abs(delta, out=delta)


def mean_edge_error(positions: np.ndarray, formation: Formation) -> np.ndarray:
    """Mean ``xi_ij`` (eq. 18) over the controlled pairs ``i < j``: positions ``(..., n, dim)`` -> ``(...)``.

    Small formations go through :func:`edge_errors`; large ones are summed pair by pair in
    compiled code (desired distances from the matrix or the template, see
    :class:`~newtonform.formation.TemplateDistances`), so no ``(n, n)`` array is built.
    """
    from .adjacency import EdgeAdjacency

    x = np.asarray(positions, dtype=float)
    if isinstance(formation.adjacency, EdgeAdjacency):  # an edge list: O(edges)
        return controlled_pair_errors(x, formation).mean(axis=-1)
    n = formation.n_robots
    lead = x.shape[:-2]
    if n * n * max(int(np.prod(lead)), 1) <= _DENSE_PAIRS:
        mask = np.triu(formation.adjacency)
        return np.ascontiguousarray(edge_errors(x, formation)[..., mask]).mean(axis=-1)
    from ._points import pair_error_sums

    d = formation.distances
    flat = x.reshape(-1, n, x.shape[-1])
    total = pair_error_sums(
        flat, formation.template, d if isinstance(d, np.ndarray) else None, formation.adjacency
    )
    count = int(formation.adjacency.sum()) // 2
    return (total / max(count, 1)).reshape(lead)


#: Pairs (times trials) up to which pair arrays are built whole; beyond, in blocks of rows.
_DENSE_PAIRS = 2**22


def convergence_steps(max_error: np.ndarray, tolerance: float, window: int = 1) -> np.ndarray:
    """First step from which ``max_error`` stays below ``tolerance``, else -1.

    Parameters
    ----------
    max_error : (..., n_steps + 1)
        Maximum pair error at each step.
    tolerance : float
    window : int, default 1
        Also -1 unless the error stays below tolerance for at least the last
        ``window`` steps (the convergence step is ``<= n_steps + 1 - window``); the
        criterion for runs with noisy observations or a moving target (the window rule).

    Returns
    -------
    ndarray of int, shape (...)
    """
    below = max_error < tolerance
    n = below.shape[-1]
    # index of the last step that is not below, +1
    last_bad = n - 1 - np.argmax(~below[..., ::-1], axis=-1)
    any_bad = (~below).any(axis=-1)
    k = np.where(any_bad, last_bad + 1, 0)
    ok = below[..., -1] & (k <= n - min(int(window), n))
    return np.where(ok, k, -1).astype(np.int64)


def steady_state_error(max_error: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and 95th percentile of the max pair error over the last ``window`` steps.

    Parameters
    ----------
    max_error : (..., n_steps + 1)
    window : int
        The whole run when it is longer than the run.

    Returns
    -------
    mean, p95 : ndarray, shape (...)
    """
    w = np.ascontiguousarray(max_error[..., -int(window) :])
    return w.mean(axis=-1), np.percentile(w, 95.0, axis=-1)


def pair_errors(positions: np.ndarray, formation: Formation) -> np.ndarray:
    """``xi_ij = | ||X_i - X_j|| - d_ij |`` (eq. 18), ``(..., n, dim)`` -> ``(..., n, n)``."""
    return np.abs(pair_distances(positions) - formation.distances)


def controlled_pair_distances(positions: np.ndarray, formation: Formation) -> np.ndarray:
    """``||X_i - X_j||`` of the controlled pairs ``i < j`` (``formation.edge_array()`` order).

    ``(..., n, dim)`` -> ``(..., n_edges)``; the arithmetic of :func:`pair_distances`, so
    the values equal its entries, but in O(edges) time and memory (and for a complete
    graph about half the work of :func:`pair_distances`, which also computes ``j < i``).
    """
    positions = np.asarray(positions, dtype=float)
    e = formation.edge_array()
    sq = np.zeros(positions.shape[:-2] + (len(e),))
    for k in range(positions.shape[-1]):
        c = positions[..., e[:, 0], k] - positions[..., e[:, 1], k]
        c *= c
        sq += c
    return np.sqrt(sq, out=sq)


def controlled_pair_errors(positions: np.ndarray, formation: Formation) -> np.ndarray:
    """``xi_ij`` (eq. 18) of the controlled pairs ``i < j``: ``(..., n, dim)`` -> ``(..., n_edges)``."""
    from .adjacency import EdgeAdjacency

    if not isinstance(formation.adjacency, EdgeAdjacency):
        return np.ascontiguousarray(pair_errors(positions, formation)[..., np.triu(formation.adjacency)])
    return np.abs(controlled_pair_distances(positions, formation) - formation.edge_distances())


def error_stats(positions: np.ndarray, formation: Formation) -> dict[str, np.ndarray]:
    """Max, mean and RMS of ``xi_ij`` over the controlled pairs ``i < j``.

    Returns
    -------
    dict with keys ``max``, ``mean``, ``rms``, each of shape ``(...)``.
    """
    # C order, so that a trial's reductions run in the same order whatever the batch size
    xi = controlled_pair_errors(positions, formation)
    return {"max": xi.max(axis=-1), "mean": xi.mean(axis=-1), "rms": np.sqrt((xi**2).mean(axis=-1))}


def oscillation_amplitude(window: np.ndarray, formation: Formation) -> np.ndarray:
    """Steady-state oscillation amplitude over a final window of positions.

    The largest half peak-to-peak swing of a controlled pair's distance,
    ``max_ij (max_k delta_ij(k) - min_k delta_ij(k)) / 2``, over the window.

    Parameters
    ----------
    window : (..., n_window, n, dim)

    Returns
    -------
    ndarray, shape (...)
    """
    e = formation.edge_array()
    if len(e) > _EDGE_LOOP_MAX:
        d = controlled_pair_distances(window, formation)  # (..., W, pairs)
        return ((d.max(axis=-2) - d.min(axis=-2)) / 2.0).max(axis=-1)
    window = np.asarray(window, dtype=float)
    flat = _compiled_window(window)
    if flat is not None:  # one compiled pass per trial, the arithmetic below: the same numbers
        from ._window_stats import pair_swings

        rows, cols = (np.ascontiguousarray(e[:, k], dtype=np.int64) for k in (0, 1))
        return pair_swings(flat, rows, cols).reshape(window.shape[:-3])
    # few pairs: one pair at a time on views, with controlled_pair_distances' arithmetic
    # (no gather of the window, no (..., W, pairs) array): the same numbers, several times faster
    out = np.zeros(window.shape[:-3])
    for i, j in e:
        sq = np.zeros(window.shape[:-2])
        for k in range(window.shape[-1]):
            c = window[..., i, k] - window[..., j, k]
            c *= c
            sq += c
        d = np.sqrt(sq, out=sq)
        np.maximum(out, (d.max(axis=-1) - d.min(axis=-1)) / 2.0, out=out)
    return out


#: Above this many controlled pairs :func:`oscillation_amplitude` works on all pairs at once.
_EDGE_LOOP_MAX = 64


def shape_error(positions: np.ndarray, template: np.ndarray) -> np.ndarray:
    """Shape error up to rotation, translation and reflection (orthogonal Procrustes).

    The RMS distance between each robot and its template point after the best
    rigid motion (reflections allowed, no scaling) of the template onto the
    positions.

    Parameters
    ----------
    positions : (..., n, dim)
    template : (n, dim)

    Returns
    -------
    ndarray, shape (...)
    """
    p = positions - positions.mean(axis=-2, keepdims=True)
    c = template - template.mean(axis=0)
    m = np.swapaxes(c, -1, -2) @ p  # (..., dim, dim)
    u, _, vt = np.linalg.svd(m)
    r = u @ vt  # best orthogonal map of c onto p
    resid = c @ r - p
    return np.sqrt((resid**2).sum(axis=-1).mean(axis=-1))


def fit_template(positions: np.ndarray, template: np.ndarray) -> np.ndarray:
    """The template moved rigidly (reflection allowed) onto ``positions`` ``(n, dim)``."""
    mu = positions.mean(axis=0)
    c = template - template.mean(axis=0)
    u, _, vt = np.linalg.svd(c.T @ (positions - mu))
    return c @ (u @ vt) + mu


def path_lengths(history: np.ndarray) -> np.ndarray:
    """Distance travelled per robot along a history ``(..., n_steps + 1, n, dim)`` -> ``(..., n)``."""
    steps = np.diff(history, axis=-3)
    return np.sqrt((steps**2).sum(axis=-1)).sum(axis=-2)


def closest_approach(history: np.ndarray) -> np.ndarray:
    """Smallest distance between any two robots over a history ``(..., k, n, dim)`` -> ``(...)``."""
    d = pair_distances(history)
    n = d.shape[-1]
    off = ~np.eye(n, dtype=bool)
    return d[..., off].min(axis=-1).min(axis=-1)


def contact_counts(positions: np.ndarray, robot_radius: float) -> np.ndarray:
    """Pairs ``i < j`` closer than ``2 robot_radius``: positions ``(..., n, dim)`` -> ``(...)`` int."""
    d = pair_distances(positions)
    n = d.shape[-1]
    iu, ju = np.triu_indices(n, 1)
    return (d[..., iu, ju] < 2.0 * float(robot_radius)).sum(axis=-1)


def contact_pairs(positions: np.ndarray, robot_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The pairs ``(i, j)``, ``i < j``, of one configuration ``(n, dim)`` closer than ``2 robot_radius``.

    All pairs are tested up to 64 robots; above, the candidates come from a cell grid
    (:func:`newtonform.safety.grid.neighbor_lists`, O(n)). Returns two int arrays,
    sorted by ``i`` then ``j``.
    """
    p = np.asarray(positions, dtype=float)
    n = p.shape[0]
    r2 = 2.0 * float(robot_radius)
    if r2 <= 0 or n < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if n <= 64:
        d = pair_distances(p)
        i, j = np.nonzero(np.triu(d < r2, 1))
        return i.astype(np.int64), j.astype(np.int64)
    from .safety.grid import neighbor_lists

    start, nbr = neighbor_lists(p, r2)
    i = np.repeat(np.arange(n), np.diff(start))
    keep = nbr > i
    i, j = i[keep], nbr[keep]
    d = np.sqrt(((p[i] - p[j]) ** 2).sum(axis=1))
    close = d < r2
    return i[close], j[close]


def final_window(steps, positions, n_steps: int, window: int, tail_positions=None):
    """The positions over a run's final window, from what the engines return.

    With ``tail_positions`` (the last ``tail`` steps and the final one, every step) the
    last ``min(tail, window)`` steps of it; otherwise the recorded positions from the
    last record at or before step ``n_steps - window`` on (every step with
    ``record_every=1``; thinned records give a shorter list over a slightly longer span).

    Parameters
    ----------
    steps : array_like of int, shape (n_records,)
        The recorded steps (``0`` and ``n_steps`` always among them).
    positions : ndarray, shape (..., n_records, n_robots, dim)
    n_steps, window : int
    tail_positions : ndarray, shape (..., tail + 1, n_robots, dim), optional

    Returns
    -------
    window_positions : ndarray, shape (..., m, n_robots, dim)
    span : int
        Steps between the first and last of them.
    """
    w = max(int(window), 1)
    if tail_positions is not None and tail_positions.shape[-3] >= 2:
        span = min(tail_positions.shape[-3] - 1, w)
        return tail_positions[..., -(span + 1) :, :, :], span
    steps = np.asarray(steps)
    before = np.flatnonzero(steps <= max(int(n_steps) - w, 0))
    first = int(before[-1]) if before.size else 0
    return positions[..., first:, :, :], int(n_steps) - int(steps[first])


def failure_classes(status, window_positions, span, step_size) -> np.ndarray:
    """Why each run ended where it did: the ``failure_class`` of :data:`FAILURE_CLASSES`.

    A refinement of ``status`` (:func:`newtonform.trajectory.classify_status`):
    ``converged`` -> ``none``, ``not_converged`` -> ``still-moving``, ``deadlock`` and
    ``failed`` unchanged, and ``stalled`` split by the motion over the final window.
    With ``thr = MOTION_FRACTION * span * step_size``, ``reach`` the largest
    ``||x_i(k) - x_i(first)||`` over the robots and the window, ``path`` the largest
    distance a robot travelled along ``window_positions`` and ``net`` the largest
    ``||x_i(last) - x_i(first)||``: ``local-minimum`` when ``reach < thr`` (stopped,
    perhaps jittering in place); else ``oscillation`` when ``net <
    OSCILLATION_NET_FRACTION * path`` (back and forth); else ``drift``.

    Parameters
    ----------
    status : array_like of str, shape (...)
    window_positions : ndarray, shape (..., m, n_robots, dim)
        From :func:`final_window`.
    span : int
        Steps covered by ``window_positions``.
    step_size : float or ndarray, shape (...)
        The run's (initial, largest) ``lambda``.

    Returns
    -------
    ndarray of str (object), shape (...)
    """
    status = np.asarray(status, dtype=object)
    wp = np.asarray(window_positions, dtype=float)
    flat = _compiled_window(wp)
    if flat is not None:  # one compiled pass per trial, the arithmetic below: the same numbers
        from ._window_stats import travel

        path, reach, net = (a.reshape(wp.shape[:-3]) for a in travel(flat))
    else:
        # one record at a time (no (..., m, n, dim) temporaries); the sums run in the order of
        # NumPy's sum over the window axis
        first = wp[..., 0, :, :]
        along = np.zeros(first.shape[:-1])  # (..., n): the distance each robot travelled
        away = _norms(first - first)  # (..., n): its distance from where it started (0 or NaN)
        reach = np.array(away.max(axis=-1))  # an array even for one window (out= below)
        one = wp.shape[-2] == 1  # one robot: NumPy sums the window's steps pairwise, below
        for k in range(1, wp.shape[-3]):
            if not one:
                along += _norms(wp[..., k, :, :] - wp[..., k - 1, :, :])
            away = _norms(wp[..., k, :, :] - first)
            np.maximum(reach, away.max(axis=-1), out=reach)
        if one:
            along = _norms(np.diff(wp, axis=-3)).sum(axis=-2)
        path = along.max(axis=-1)
        net = away.max(axis=-1)
    thr = MOTION_FRACTION * float(span) * np.asarray(step_size, dtype=float)
    kind = np.where(reach < thr, 0, np.where(net < OSCILLATION_NET_FRACTION * path, 1, 2))
    stalled = np.array(["local-minimum", "oscillation", "drift"], dtype=object)[kind]
    out = np.full(status.shape, None, dtype=object)
    for name, cls in (*_STATUS_CLASSES.items(), ("stalled", None)):
        at = status == name
        out[at] = np.broadcast_to(stalled, status.shape)[at] if cls is None else cls
    unknown = np.equal(out, None)
    if unknown.any():
        raise InputError(
            f"failure_classes got the status {status[unknown].flat[0]!r}; expected one of "
            f"{', '.join([*_STATUS_CLASSES, 'stalled'])}"
        )
    return out if out.ndim else out.item()


#: The failure class of each status but ``stalled`` (which :func:`failure_classes` splits).
_STATUS_CLASSES = {
    "converged": "none",
    "not_converged": "still-moving",
    "deadlock": "deadlock",
    "failed": "failed",
}


#: Windows (trials x records x robots) from which the window statistics run compiled.
_COMPILED_WINDOW = 10_000


def _compiled_window(window: np.ndarray) -> np.ndarray | None:
    """``window`` as a C array ``(n_trials, m, n, dim)`` for :mod:`newtonform._window_stats`, or None.

    None (NumPy computes it) for small windows, where compiling would cost more than it
    saves, for an empty window, for one robot (whose steps NumPy sums pairwise) and for 8
    or more coordinates.
    """
    if window.ndim < 3 or window.shape[-3] == 0 or window.shape[-2] < 2:
        return None
    if window.size < _COMPILED_WINDOW * window.shape[-1]:
        return None
    from ._window_stats import MAX_DIM

    if not 1 <= window.shape[-1] <= MAX_DIM:
        return None
    return np.ascontiguousarray(window.reshape((-1,) + window.shape[-3:]))


def _norms(d: np.ndarray) -> np.ndarray:
    """``sqrt((d**2).sum(axis=-1))``, bit for bit, without NumPy's slow reduction over a short axis.

    The squares are summed in index order, as NumPy sums fewer than 8 terms; longer
    axes go through NumPy.
    """
    if d.shape[-1] >= 8 or d.shape[-1] == 0:
        return np.sqrt((d**2).sum(axis=-1))
    s = d[..., 0] ** 2
    for k in range(1, d.shape[-1]):
        s += d[..., k] ** 2
    return np.sqrt(s, out=s)


#: Recent physical limits by the SHA-256 of their inputs, so that the cells of a sweep that
#: share their starts compute them once per process.
_LIMITS: OrderedDict = OrderedDict()
_LIMITS_SIZE = 64


def _physical_limit(x0: np.ndarray, template: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """:func:`newtonform.alignment.physical_limit`, NaN beyond 3-D, cached on the inputs' bytes."""
    if x0.shape[-1] > 3:
        return np.full(x0.shape[:-2], np.nan)
    key = hashlib.sha256()
    for a in (x0, template, lam):
        a = np.ascontiguousarray(a, dtype=float)
        key.update(str(a.shape).encode())
        key.update(a.tobytes())
    k = key.hexdigest()
    if k in _LIMITS:
        _LIMITS.move_to_end(k)
        return _LIMITS[k].copy()
    from .alignment import physical_limit

    tol = LIMIT_STEP_TOL * float(np.min(lam))
    out = np.asarray(physical_limit(x0, template, lam, tol=tol))
    _LIMITS[k] = out.copy()
    while len(_LIMITS) > _LIMITS_SIZE:
        _LIMITS.popitem(last=False)
    return out


def alignment_columns(initial_positions, final_positions, template, step_size, convergence_step) -> dict:
    """The columns ``physical_limit`` ... ``mirrored`` of :data:`METRIC_COLUMNS`.

    Parameters
    ----------
    initial_positions, final_positions : ndarray, shape (..., n_robots, dim)
    template : ndarray, shape (n_robots, dim)
    step_size : float or ndarray, shape (...)
        The initial ``lambda`` (the largest over the robots: the limit stays a lower bound).
    convergence_step : int or ndarray of int, shape (...)
        -1 where the run did not converge.

    Returns
    -------
    dict of ndarray, shape (...) each: ``physical_limit`` (steps, NaN beyond 3-D),
    ``steps_over_limit``, ``procrustes_residual``, ``procrustes_residual_reflected``,
    ``mirrored``.
    """
    from .alignment import MIRROR_TOL, procrustes_residual

    lam = np.asarray(step_size, dtype=float)
    limit = _physical_limit(
        np.asarray(initial_positions, dtype=float), np.asarray(template, dtype=float), lam
    )
    k = np.asarray(convergence_step, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where((k >= 0) & (limit > 0), k / np.where(limit > 0, limit, 1.0), np.nan)
    proper = procrustes_residual(final_positions, template, reflection=False)
    reflected = procrustes_residual(final_positions, template, reflection=True)
    return {
        "physical_limit": limit,
        "steps_over_limit": ratio,
        "procrustes_residual": proper,
        "procrustes_residual_reflected": reflected,
        "mirrored": proper - reflected > MIRROR_TOL,
    }


def failure_columns(res, batch: bool = False) -> dict:
    """``failure_class``, ``fine_convergence_step`` and the alignment columns of a run.

    Parameters
    ----------
    res : Trajectory or BatchResult
    batch : bool, default False
        True for a BatchResult: arrays of shape ``(n_trials,)``; else Python scalars.
    """
    lead = (slice(None),) if batch else ()
    tail = getattr(res, "tail_positions", None)
    wpos, span = final_window(res.steps, res.positions, res.n_steps, res.window, tail)
    lam = res.step_sizes[(*lead, 0)].max(axis=-1)
    status = res.status
    fine = convergence_steps(res.max_error, FINE_TOLERANCE, res.convergence_window)
    fine = np.where(res.failed, -1, fine)
    conv = res.convergence_step
    conv = np.asarray(-1 if conv is None else conv)
    out = {
        "failure_class": failure_classes(status, wpos, span, lam),
        "fine_convergence_step": fine,
        **alignment_columns(
            res.positions[(*lead, 0)], res.final_positions, res.formation.template, lam, conv
        ),
    }
    if not batch:
        out = {k: (v if isinstance(v, str) else np.asarray(v).item()) for k, v in out.items()}
    return out


def _path_means(err):
    if err is None:
        return None
    return err.mean(axis=-1), err[..., -1]


def batch_metrics(batch) -> dict[str, np.ndarray]:
    """Per-trial metrics of a batch, one array of shape ``(n_trials,)`` per column.

    Columns are :data:`METRIC_COLUMNS`. ``convergence_step`` is -1 for trials
    that did not converge; ``oscillation`` is computed over
    ``batch.tail_positions`` when the batch has them, else over the recorded
    positions' last half (NaN with fewer than two records).
    """
    with batch._steps_computed_once():  # the status and several columns read them
        return _batch_metrics(batch)


def _batch_metrics(batch) -> dict[str, np.ndarray]:
    final = batch.final_positions
    stats = error_stats(final, batch.formation)
    if batch.tail_positions is not None:
        osc = oscillation_amplitude(batch.tail_positions, batch.formation)
    elif batch.positions.shape[1] >= 2:
        half = batch.positions[:, batch.positions.shape[1] // 2 :]
        osc = oscillation_amplitude(half, batch.formation)
    else:
        osc = np.full(batch.n_trials, np.nan)
    steady = steady_state_error(batch.max_error, batch.window)
    return {
        "converged": batch.converged,
        "convergence_step": batch.convergence_step,
        "final_max_error": batch.final_max_error,
        "final_mean_error": stats["mean"],
        "final_rms_error": stats["rms"],
        "oscillation": osc,
        "shape_error": shape_error(final, batch.formation.template),
        "path_length_mean": batch.path_length.mean(axis=1),
        "path_length_max": batch.path_length.max(axis=1),
        "steady_error_mean": steady[0],
        "steady_error_p95": steady[1],
        "min_distance": batch.min_distance,
        "n_degenerate": batch.n_degenerate,
        "failed": batch.failed,
        **_scene_columns(batch, batch.n_trials),
        **failure_columns(batch, True),
    }


def _scene_columns(res, n_trials) -> dict:
    """The scene columns of a BatchResult (arrays) or a Trajectory (scalars)."""
    nan = np.full(n_trials, np.nan) if n_trials is not None else float("nan")
    path = _path_means(res.tracking_error)
    shape = None if res.motion_shape_error is None else res.motion_shape_error.mean(axis=-1)
    out = {
        "status": res.status,
        "n_collisions": res.n_collisions,
        "n_colliding_pairs": res.n_colliding_pairs,
        "first_collision_step": res.first_collision_step,
        "min_clearance": res.min_distance - 2.0 * res.formation.robot_radius,
        "n_obstacle_collisions": res.n_obstacle_collisions,
        "min_obstacle_clearance": res.min_obstacle_clearance,
        "n_filter_stops": res.n_filter_stops,
        "n_filter_active": res.n_filter_active,
        "n_filter_relaxed": res.n_filter_relaxed,
        "tracking_error_mean": nan if path is None else path[0],
        "tracking_error_final": nan if path is None else path[1],
        "motion_shape_error_mean": nan if shape is None else shape,
        "n_saturated": res.n_saturated,
        "max_waypoint_lag": res.max_waypoint_lag,
        "final_body_max_error": error_stats(res.final_positions, res.formation)["max"],
    }
    if n_trials is None:
        out = {
            k: (v if isinstance(v, str) else v.item() if isinstance(v, np.generic | np.ndarray) else v)
            for k, v in out.items()
        }
    return out


def trajectory_metrics(traj, *, window: int = 100) -> dict[str, float]:
    """The :data:`METRIC_COLUMNS` of one trajectory; oscillation over its last ``window`` records."""
    stats = error_stats(traj.final_positions, traj.formation)
    w = traj.positions[-(window + 1) :]
    k = traj.convergence_step
    return {
        "converged": traj.converged,
        "convergence_step": -1 if k is None else k,
        "final_max_error": traj.final_max_error,
        "final_mean_error": float(stats["mean"]),
        "final_rms_error": float(stats["rms"]),
        "oscillation": float(oscillation_amplitude(w, traj.formation)) if len(w) > 1 else float("nan"),
        "shape_error": float(shape_error(traj.final_positions, traj.formation.template)),
        "path_length_mean": float(traj.path_length.mean()),
        "path_length_max": float(traj.path_length.max()),
        "steady_error_mean": traj.steady_error[0],
        "steady_error_p95": traj.steady_error[1],
        "min_distance": traj.min_distance,
        "n_degenerate": traj.n_degenerate,
        "failed": traj.failed,
        **_scene_columns(traj, None),
        **failure_columns(traj, False),
    }
