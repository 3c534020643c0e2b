"""The simulation loop: synchronous steps of a controller over a batch of trials.

:func:`simulate_batch` is the one engine; :func:`simulate` runs a single trial
through it. Each step ``k``:

1. the controller computes every robot's move from the step-``k`` positions
   (NOTES.md section 2) with the step sizes ``lambda_i(k)``;
2. all robots move at once: ``X_i(k+1) = X_i(k) + move_i`` (eq. 15);
3. the step-size rule gives ``lambda_i(k+1)`` from ``lambda_i(k)`` and
   ``xi_ij(k)`` (the adaptive rule halves it, section II).

The driving loop is short on purpose, so that users can write their own::

    ctrl = make_law("newton-pairwise", formation)
    rule = make_step_rule(adaptive=True)
    for k in range(n_steps):
        out = ctrl.step(x, lam)         # x: (n_trials, n_robots, dim)
        x = x + out.displacement
        lam = rule.update(lam, out.max_error)

For the compiled laws (``newton-pairwise``, ``gradient-squared``,
``gradient-distance``, ``consensus``, bound by :func:`make_law` or passed
as instances of exactly those classes) :func:`simulate_batch` runs this loop
inside the compiled engine (:func:`newtonform.kernels.run_batch`), which uses
the same per-robot kernels as ``ctrl.step`` and gives the same numbers; other
controllers (``newton-single``, subclasses) run the loop above in Python.
"""

from __future__ import annotations

import os

import numpy as np

from ._tolerances import DEFAULT_TOLERANCE
from ._validation import check_array, check_float, check_int
from .exceptions import InputError
from .formation import Formation
from .kernels import LawSpec, run_batch
from .kernels.step import check_magnitude
from .laws import (
    Consensus,
    GradientDistance,
    GradientSquared,
    Law,
    NewtonPairwise,
    make_law,
)
from .step_size import make_step_rule
from .trajectory import BatchResult, Trajectory

__all__ = ["simulate", "simulate_batch", "random_initial_positions", "DEFAULT_BOX"]

#: Default region of random initial positions: uniform in ``[0, 10]^dim``.
DEFAULT_BOX = (0.0, 10.0)


def _resolve_formation(formation) -> Formation:
    if isinstance(formation, Formation):
        return formation
    if isinstance(formation, str):
        from .shapes import get_formation

        return get_formation(formation)
    raise InputError(f"formation must be a Formation or a built-in name; got {type(formation).__name__}")


def random_initial_positions(
    formation, *, n_trials: int | None = None, box=DEFAULT_BOX, rng=None
) -> np.ndarray:
    """Uniform random initial positions in the box ``[low, high]^dim``.

    Parameters
    ----------
    formation : Formation or str
    n_trials : int, optional
        Without it the result is one configuration ``(n_robots, dim)``; with it
        ``(n_trials, n_robots, dim)``.
    box : (float, float), default (0, 10)
    rng : None, int, numpy.random.SeedSequence or numpy.random.Generator
        Normalized with ``numpy.random.default_rng``.
    """
    f = _resolve_formation(formation)
    low, high = _check_box(box, "random_initial_positions")
    rng = np.random.default_rng(rng)
    shape = (
        (f.n_robots, f.dim)
        if n_trials is None
        else (check_int(n_trials, "n_trials", "random_initial_positions", low=1), f.n_robots, f.dim)
    )
    return rng.uniform(low, high, size=shape)


def _check_box(box, where: str) -> tuple[float, float]:
    try:
        low, high = box
    except (TypeError, ValueError):
        raise InputError(
            f"The 'box' parameter of {where} must be a pair (low, high). Got {box!r} instead."
        ) from None
    low = check_float(low, "box low", where)
    high = check_float(high, "box high", where)
    if not high > low:
        raise InputError(f"The 'box' parameter of {where} needs high > low. Got {box!r} instead.")
    return low, high


def simulate_batch(
    formation,
    initial_positions,
    *,
    n_steps: int,
    step_size=0.01,
    adaptive: bool = False,
    method: str | Law = "newton-pairwise",
    weighting: str | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    record_every: int | None = 1,
    tail: int = 0,
    progress: bool = False,
    meta: list | None = None,
    **options,
) -> BatchResult:
    """Simulate ``n_trials`` independent runs at once.

    Parameters
    ----------
    formation : Formation or str
        The formation, or a built-in name.
    initial_positions : array_like, shape (n_trials, n_robots, dim)
    n_steps : int
        Number of steps, ``>= 0``.
    step_size : float or array_like, shape (n_robots,) or (n_trials, n_robots)
        Initial ``lambda_i > 0`` (eq. 15), default 0.01 as in the paper.
    adaptive : bool, default False
        Use the paper's adaptive halving rule.
    method : str or Law
        A registered method name (``newton-pairwise``, ``newton-single``, ...) or
        a controller already bound to ``formation``.
    weighting : {"error", "inverse", "sum"}, optional
        For ``newton-pairwise``; default ``"error"`` (eq. 19).
    tolerance : float, default 0.05
        Convergence tolerance on the max pair error.
    record_every : int or None, default 1
        Record positions every this many steps (the initial and final steps
        always); ``None`` records only those two.
    tail : int, default 0
        Also keep the positions of the last ``tail`` steps and the final one,
        ``BatchResult.tail_positions`` of shape ``(n_trials, tail + 1, n_robots,
        dim)``, for steady-state metrics (oscillation) when ``record_every`` thins.
    progress : bool
        Show a progress bar.
    meta : list of dict, optional
        Per-trial metadata stored with the result.
    **options
        Further controller options (e.g. ``singular_tol``).

    Returns
    -------
    BatchResult
    """
    where = "simulate"
    f = _resolve_formation(formation)
    n_steps = check_int(n_steps, "n_steps", where, low=0)
    tolerance = check_float(tolerance, "tolerance", where, low=0.0, low_open=True)
    if record_every is not None:
        record_every = check_int(record_every, "record_every", where, low=1)
    tail = min(check_int(tail, "tail", where, low=0), n_steps)
    x = check_array(initial_positions, "initial_positions", where, shape=(None, f.n_robots, f.dim)).copy()
    n_trials = x.shape[0]
    if n_trials < 1:
        raise InputError(f"The 'initial_positions' parameter of {where} needs at least one trial.")
    lam = _step_sizes(step_size, n_trials, f.n_robots, where)
    if isinstance(method, Law):
        if not _same_formation(method.formation, f):
            raise InputError("the controller passed as method is bound to a different formation")
        ctrl = method
    else:
        if weighting is not None:
            options["weighting"] = weighting
        ctrl = make_law(method, f, **options)
    rule = make_step_rule(bool(adaptive))

    every = record_every or max(n_steps, 1)
    n_records = n_steps // every + 1 + (n_steps % every != 0)
    _check_memory(n_trials, n_records, n_steps, tail, f.n_robots, f.dim)
    rec_steps = sorted(set(range(0, n_steps + 1, every)) | {0, n_steps})
    spec = _kernel_spec(ctrl)
    if spec is not None:
        check_magnitude(
            float(np.abs(x).max(initial=0.0)) + n_steps * float(lam.max(initial=0.0)),
            "positions (initial ones plus n_steps times the step size)",
        )
        bar = _progress(n_steps, progress, f"{ctrl.name} {f.name}")
        try:
            run = run_batch(
                spec,
                ctrl.formation,
                x,
                lam,
                n_steps=n_steps,
                adaptive=bool(adaptive),
                record_steps=rec_steps,
                tail=tail,
                progress=None if bar is None else bar.update,
            )
        finally:
            if bar is not None:
                bar.close()
        return BatchResult(
            formation=f,
            method=ctrl.name,
            config=ctrl.config,
            tolerance=tolerance,
            adaptive=bool(adaptive),
            steps=np.array(rec_steps),
            positions=run.positions,
            step_sizes=run.step_sizes,
            max_error=run.max_error,
            min_distance=run.min_distance,
            path_length=run.path_length,
            n_degenerate=run.n_degenerate,
            failed=run.failed,
            meta=list(meta) if meta is not None else [{} for _ in range(n_trials)],
            tail_positions=run.tail_positions,
        )
    rec_index = {s: r for r, s in enumerate(rec_steps)}
    positions = np.empty((n_trials, len(rec_steps), f.n_robots, f.dim))
    sizes = np.empty((n_trials, len(rec_steps), f.n_robots))
    max_error = np.empty((n_trials, n_steps + 1))
    min_distance = np.full(n_trials, np.inf)
    path_length = np.zeros((n_trials, f.n_robots))
    n_degenerate = np.zeros(n_trials, dtype=np.int64)
    failed = np.zeros(n_trials, dtype=bool)
    positions[:, 0], sizes[:, 0] = x, lam
    tail_positions = np.empty((n_trials, tail + 1, f.n_robots, f.dim)) if tail else None
    if tail_positions is not None and n_steps == tail:
        tail_positions[:, 0] = x

    bar = _progress(n_steps, progress, f"{ctrl.name} {f.name}")
    try:
        for k in range(n_steps + 1):
            out = ctrl.step(x, lam)
            max_error[:, k] = out.max_error.max(axis=1)
            np.minimum(min_distance, out.min_distance, out=min_distance)
            if k == n_steps:
                break
            n_degenerate += out.n_degenerate
            disp = out.displacement
            bad = ~np.isfinite(disp).all(axis=(1, 2))
            if bad.any():
                disp[bad] = 0.0
                failed |= bad
            path_length += np.sqrt(np.einsum("tik,tik->ti", disp, disp))
            x += disp
            lam = rule.update(lam, out.max_error)
            r = rec_index.get(k + 1)
            if r is not None:
                positions[:, r], sizes[:, r] = x, lam
            if tail_positions is not None and k + 1 >= n_steps - tail:
                tail_positions[:, k + 1 - (n_steps - tail)] = x
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return BatchResult(
        formation=f,
        method=ctrl.name,
        config=ctrl.config,
        tolerance=tolerance,
        adaptive=bool(adaptive),
        steps=np.array(rec_steps),
        positions=positions,
        step_sizes=sizes,
        max_error=max_error,
        min_distance=min_distance,
        path_length=path_length,
        n_degenerate=n_degenerate,
        failed=failed,
        meta=list(meta) if meta is not None else [{} for _ in range(n_trials)],
        tail_positions=tail_positions,
    )


def simulate(
    formation,
    initial_positions,
    *,
    n_steps: int,
    step_size=0.01,
    adaptive: bool = False,
    method: str | Law = "newton-pairwise",
    weighting: str | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    record_every: int | None = 1,
    progress: bool = False,
    meta: dict | None = None,
    **options,
) -> Trajectory:
    """Simulate one run of a formation controller (paper section II-III).

    Parameters
    ----------
    formation : Formation or str
    initial_positions : array_like, shape (n_robots, dim)
    n_steps, step_size, adaptive, method, weighting, tolerance, record_every, progress
        As in :func:`simulate_batch`; ``step_size`` is a float or ``(n_robots,)``.
    meta : dict, optional
        Metadata stored with the trajectory (seed, ...).

    Returns
    -------
    Trajectory
        ``positions`` has shape ``(n_steps + 1, n_robots, dim)`` when
        ``record_every == 1``.

    Examples
    --------
    >>> import newtonform as nf
    >>> f = nf.get_formation("paper-triangle")
    >>> x0 = nf.random_initial_positions(f, rng=0)
    >>> traj = nf.simulate(f, x0, n_steps=1400, adaptive=True)
    >>> traj.positions.shape
    (1401, 6, 2)
    """
    f = _resolve_formation(formation)
    x0 = check_array(initial_positions, "initial_positions", "simulate", shape=(f.n_robots, f.dim))
    lam = np.asarray(step_size, dtype=float) if not np.isscalar(step_size) else step_size
    batch = simulate_batch(
        f,
        x0[None],
        n_steps=n_steps,
        step_size=lam if np.isscalar(lam) else lam[None],
        adaptive=adaptive,
        method=method,
        weighting=weighting,
        tolerance=tolerance,
        record_every=record_every,
        progress=progress,
        meta=[dict(meta or {})],
        **options,
    )
    return batch.trajectory(0)


def _same_formation(a: Formation, b: Formation) -> bool:
    """Whether two formations have the same desired distances.

    Two template-storage formations compare their templates, which keeps the
    check free of ``(n, n)`` arrays.
    """
    if a is b:
        return True
    if a.n_robots != b.n_robots:
        return False
    if a.distance_storage == b.distance_storage == "template":
        return np.array_equal(a.template, b.template)
    return np.array_equal(np.asarray(a.distances), np.asarray(b.distances))


def _kernel_spec(ctrl: Law) -> LawSpec | None:
    """The compiled law that ``ctrl.step`` runs, or None for controllers stepped in Python.

    Only instances of exactly the compiled classes qualify: a subclass may
    override ``_step``, and then only its own ``step`` has its semantics.
    """
    cls = type(ctrl)
    if cls is NewtonPairwise:
        return LawSpec.newton(ctrl.weighting, ctrl.singular_tol)
    if cls in (GradientSquared, GradientDistance):
        return LawSpec.gradient(ctrl.name, ctrl.gain)
    if cls is Consensus:
        return LawSpec.consensus(ctrl._offset, ctrl.gain)
    return None


def _step_sizes(step_size, n_trials: int, n_robots: int, where: str) -> np.ndarray:
    if np.isscalar(step_size):
        lam = check_float(step_size, "step_size", where, low=0.0, low_open=True)
        return np.full((n_trials, n_robots), lam)
    arr = np.asarray(step_size, dtype=float)
    try:
        arr = np.broadcast_to(arr, (n_trials, n_robots)).copy()
    except ValueError:
        raise InputError(
            f"The 'step_size' parameter of {where} must be a float or have shape ({n_robots},) "
            f"or ({n_trials}, {n_robots}). Got shape {arr.shape} instead."
        ) from None
    if not np.all(np.isfinite(arr) & (arr > 0)):
        raise InputError(
            f"The 'step_size' parameter of {where} must be finite and > 0 for every robot. "
            f"Got {float(arr[~(np.isfinite(arr) & (arr > 0))][0])!r}."
        )
    return arr


def _progress(total: int, enabled: bool, desc: str):
    if not enabled or total == 0:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="step", leave=False)


def _check_memory(n_trials: int, n_records: int, n_steps: int, tail: int, n_robots: int, dim: int) -> None:
    """Refuse a run whose recorded arrays would not fit in this machine's memory."""
    need = (
        8
        * n_trials
        * (n_records * n_robots * (dim + 1) + (n_steps + 1) + (tail + 1 if tail else 0) * n_robots * dim)
    )
    try:
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):  # pragma: no cover - non-POSIX
        return
    if need > have:
        raise InputError(
            f"this run would record {need / 1e9:.3g} GB ({n_trials} trial(s) x {n_records} "
            f"recorded step(s) x {n_robots} robots, plus the error of each of {n_steps + 1} steps) "
            f"but the machine has {have / 1e9:.3g} GB: record fewer steps (record_every) or "
            "simulate fewer steps or trials"
        )
