import numpy as np
import pytest

import newtonform as nf


def test_full_newton_reaches_a_paper_target():
    res = nf.navigate([[1, 1], [2, 3], [3, 8]], [2.5, 2.0])
    assert res.status == "reached"
    assert res.target_index == 1
    assert res.distance < 1e-9
    assert res.path.shape == (res.n_steps + 1, 2)
    assert res.residual[-1] < 1e-8


def test_limited_steps_never_exceed_lambda():
    res = nf.navigate([[1, 1], [2, 3], [3, 8]], [2.5, 2.0], step_size=0.1, max_steps=500)
    steps = np.linalg.norm(np.diff(res.path, axis=0), axis=1)
    assert res.status == "reached"
    assert steps.max() <= 0.1 + 1e-12


def test_singular_start_is_reported():
    res = nf.navigate([[1, 1], [2, 3], [3, 8]], [3.0, 6.0])
    assert res.status == "singular"
    assert "singular" in res.message
    assert np.all(np.isfinite(res.path))


def test_max_steps_reached():
    res = nf.navigate([[1, 1], [2, 3], [3, 8]], [4.0, 4.0], step_size=0.01, max_steps=5)
    assert res.status == "max_steps"
    assert res.n_steps == 5


def test_3d_navigation():
    z = [[0.0, 1.0, 2.0], [1.0, 3.0, -1.0]]
    res = nf.navigate(z, [0.2, 1.3, 1.5], max_steps=50)
    assert res.status == "reached"


def test_bad_start():
    with pytest.raises(nf.InputError, match="shape"):
        nf.navigate([[1, 1], [2, 3]], [1.0, 2.0, 3.0])


def test_divergence_is_a_status_not_an_overflow():
    # the start's Newton step overflows (16 targets: a product of 32 lengths of about 1e25):
    # the path stops there, with no warning (filterwarnings=error)
    targets = [[i, (7 * i) % 5] for i in range(16)]
    res = nf.navigate(targets, [1e25, 1e25])
    assert res.status == "diverged" and "diverged" in res.message
    assert np.all(np.isfinite(res.path))


def test_coordinates_beyond_the_limit_are_refused():
    with pytest.raises(nf.InputError, match="'start'.*1e\\+30"):
        nf.navigate([[1, 1], [2, 3], [3, 8]], [1e200, 1e200])
    with pytest.raises(nf.InputError, match="'targets'.*1e\\+30"):
        nf.navigate([[1, 1], [1e300, 3]], [0, 0])
    with pytest.raises(nf.InputError, match="'step_size'"):
        nf.navigate([[1, 1], [2, 3]], [0, 0], step_size=1e300)
    with pytest.raises(nf.InputError, match="max_steps = 2000000000 .* GB"):
        nf.navigate([[1, 1], [2, 3]], [0, 0], step_size=1e-9, max_steps=2 * 10**9)


def test_nearest_target():
    tf = nf.TargetFunction([[1, 1], [2, 3], [3, 8]])
    i, d = tf.nearest_target([2.1, 3.0])
    assert i == 1 and d == pytest.approx(0.1)
