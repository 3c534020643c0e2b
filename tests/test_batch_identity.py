"""A trial's result never depends on its batch, chunking, threads or distance storage.

For every registered law (iterating ``LAWS``, so laws registered later are covered),
``simulate(seed=key_t)`` of trial ``t`` alone is compared bit for bit with row ``t`` of
``simulate_batch`` over batches of several sizes, with and without progress chunking
(about 100 chunks of steps) and with one or two threads, on the compiled path and on the
NumPy path (each law's ``_step_numpy`` reference run by the Python loop), with the
paper's ideal sensing and with noisy, range-limited sensing. Formations of 3 to 12
robots: 8 to 12 neighbours is where ``newton-single``'s interpolation over many targets
used to depend on the batch.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

import newtonform as nf
from newtonform._rng import trial_keys
from newtonform.kernels.engine import LANE_MAX_ROBOTS
from newtonform.laws import LAWS, Law

SIZES = (3, 5, 9, 12)
N_TRIALS = 4
N_STEPS = 30
CONDITIONS = {"ideal": {}, "noisy": {"noise_std": 0.05, "sensing_radius": 7.0}}


def _formation(n: int, storage: str = "matrix") -> nf.Formation:
    pts = np.random.default_rng(100 + n).uniform(0.0, 4.0, (n, 2))
    return nf.Formation.from_points(pts, name=f"random-{n}", distance_storage=storage)


def _numpy_law(cls, formation):
    """``cls`` bound to ``formation``, stepping with its NumPy reference (so the Python loop runs)."""
    if not hasattr(cls, "_step_numpy"):
        return None

    class NumpyReference(cls):
        def _step(self, positions, step_sizes, observed, visible):
            return self._step_numpy(positions, step_sizes, observed, visible)

    return NumpyReference(formation)


def _runs(method, f, x0, keys, options):
    """Trajectories of each trial alone, and batches of every size and chunking."""
    common = dict(n_steps=N_STEPS, step_size=0.05, step_rule="adaptive", **options)
    alone = [nf.simulate(f, x0[t], seed=keys[t : t + 1], method=method, **common) for t in range(len(x0))]
    batches = [
        nf.simulate_batch(f, x0, seed=keys, method=method, **common),
        nf.simulate_batch(f, x0[:3], seed=keys[:3], method=method, **common),
        nf.simulate_batch(f, x0[1:], seed=keys[1:], method=method, progress="chunked", **common),
    ]
    return alone, batches, (0, 0, 1)


def _check(alone, batches, offsets, what):
    for batch, first in zip(batches, offsets, strict=True):
        for r in range(batch.positions.shape[0]):
            t = first + r
            assert np.array_equal(alone[t].positions, batch.positions[r]), f"{what}: trial {t} positions"
            assert np.array_equal(alone[t].max_error, batch.max_error[r]), f"{what}: trial {t} errors"
            assert np.array_equal(alone[t].step_sizes, batch.step_sizes[r]), f"{what}: trial {t} sizes"


def _laws_on_paths():
    for name in LAWS.names():
        yield pytest.param(name, "default", id=f"{name}-default")
        if hasattr(LAWS[name], "_step_numpy"):
            yield pytest.param(name, "numpy", id=f"{name}-numpy")


@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize(("name", "path"), list(_laws_on_paths()))
def test_trial_is_independent_of_its_batch(name, path, condition, capsys):
    cls = LAWS[name]
    for n in SIZES:
        f = _formation(n)
        if f.dim < cls.min_dim:
            continue
        x0 = nf.random_initial_positions(f, n_trials=N_TRIALS, rng=n)
        keys = trial_keys(7, N_TRIALS)
        method = name if path == "default" else _numpy_law(cls, f)
        alone, batches, offsets = _runs(method, f, x0, keys, CONDITIONS[condition])
        _check(alone, batches, offsets, f"{name} ({path}, {condition}), {n} robots")
        assert not np.array_equal(alone[0].positions[-1], alone[0].positions[0])  # the robots moved
    capsys.readouterr()  # the progress bars


@pytest.mark.parametrize("name", LAWS.names())
def test_trial_is_independent_of_the_thread_count(name):
    cls = LAWS[name]
    f = _formation(12)
    x0 = nf.random_initial_positions(f, n_trials=N_TRIALS, rng=1)
    keys = trial_keys(3, N_TRIALS)
    common = dict(n_steps=N_STEPS, step_size=0.05, seed=keys, method=name)
    if f.dim < cls.min_dim:
        pytest.skip(f"{name} needs dim >= {cls.min_dim}")
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = nf.simulate_batch(f, x0, **common)
    finally:
        numba.set_num_threads(threads)
    many = nf.simulate_batch(f, x0, **common)
    assert np.array_equal(one.positions, many.positions)


def _storages_match(name, n, condition):
    cls = LAWS[name]
    mat, tmp = _formation(n, "matrix"), _formation(n, "template")
    if mat.dim < cls.min_dim:
        return
    x0 = nf.random_initial_positions(mat, n_trials=3, rng=n)
    keys = trial_keys(5, 3)
    common = dict(n_steps=N_STEPS, step_size=0.05, seed=keys, method=name, **CONDITIONS[condition])
    a = nf.simulate_batch(mat, x0, **common)
    b = nf.simulate_batch(tmp, x0, **common)
    what = f"{name}, {n} robots, {condition}"
    if n <= LANE_MAX_ROBOTS or _numpy_only(name):
        assert np.array_equal(a.positions, b.positions), what
        assert np.array_equal(a.max_error, b.max_error), what
    else:
        # Above LANE_MAX_ROBOTS the sums over the other robots run in SIMD partial sums, and
        # the loop that computes d_ij from the template is compiled (and split into partial
        # sums) differently from the one that reads a matrix row: the last bits differ.
        np.testing.assert_allclose(b.positions, a.positions, rtol=0, atol=1e-12, err_msg=what)
        np.testing.assert_allclose(b.max_error, a.max_error, rtol=0, atol=1e-12, err_msg=what)


def _numpy_only(name: str) -> bool:
    return LAWS[name].kernel is Law.kernel


@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("name", LAWS.names())
def test_template_and_matrix_storage_agree(name, condition):
    # 40 robots: the compiled engine with the other robots in the SIMD lanes (ideal sensing only,
    # to keep the number of compiled variants small)
    for n in (4, 12) if condition != "ideal" or _numpy_only(name) else (4, 12, 40):
        _storages_match(name, n, condition)
