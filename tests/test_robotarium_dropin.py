"""newtonform.robotarium against the vendored Robotarium simulator (rps 2.1.0) itself.

The barrier certificates are compared with rps's own functions run with cvxopt at a
1e-10 tolerance (rps sets 1e-2); the mappings with rps's to 1e-12.
"""

import math
import sys
import warnings

import numpy as np
import pytest

from _rps import RPS  # noqa: E402

if not (RPS / "rps").is_dir():
    pytest.skip(f"the vendored Robotarium simulator is absent ({RPS})", allow_module_level=True)
pytest.importorskip("cvxopt", reason="rps needs cvxopt (the dev extra)")
if str(RPS) not in sys.path:
    sys.path.insert(0, str(RPS))

import cvxopt.solvers  # noqa: E402
import rps.utilities.barrier_certificates as rbc  # noqa: E402
import rps.utilities.transformations as rtr  # noqa: E402

import newtonform.robotarium as nfr  # noqa: E402
from newtonform import InputError  # noqa: E402

#: cvxopt at 1e-10 answers to about this (m/s) on these problems (an interior-point
#: method's duality gap of 1e-10 bounds the distance to the solution by about its root).
CVXOPT_ATOL = 5e-6

#: Against DAQP at 1e-12 on rps's own QP (captured from rps's _solve_qp).
EXACT_ATOL = 1e-8


@pytest.fixture
def tight_cvxopt():
    """cvxopt at 1e-10 for the duration of a test (rps's module sets 1e-2)."""
    opts = cvxopt.solvers.options
    saved = dict(opts)
    opts.update(reltol=1e-10, abstol=1e-10, feastol=1e-10, maxiters=200, show_progress=False)
    yield
    opts.clear()
    opts.update(saved)


def configs(rng, n_cases, n_max=12, boundary=(-1.6, 1.6, -1.0, 1.0)):
    """Random crowded poses (3, N) and nominal velocities (2, N), robots at least 0.16 m apart."""
    for _ in range(n_cases):
        n = int(rng.integers(2, n_max + 1))
        side = 0.22 * math.sqrt(n) + 0.2
        x = np.empty((3, n))
        k = 0
        while k < n:
            p = rng.uniform([-side, -side * 0.6], [side, side * 0.6])
            p = np.clip(p, [boundary[0] + 0.12, boundary[2] + 0.12], [boundary[1] - 0.12, boundary[3] - 0.12])
            if k == 0 or np.min(np.linalg.norm(x[:2, :k].T - p, axis=1)) > 0.16:
                x[:2, k] = p
                k += 1
        x[2] = rng.uniform(-np.pi, np.pi, n)
        dxi = rng.normal(size=(2, n)) * 0.15
        yield x, dxi


def run_rps(f, *args):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        out = f(*args)
    return out, any("QP failed" in str(m.message) for m in w)


CASES = {
    "si": (rbc.create_si_barrier_certificate, nfr.create_si_barrier_certificate, {}, "si"),
    "si-boundary": (
        rbc.create_si_barrier_certificate_with_boundary,
        nfr.create_si_barrier_certificate_with_boundary,
        {},
        "si",
    ),
    "uni": (rbc.create_uni_barrier_certificate, nfr.create_uni_barrier_certificate, {}, "uni"),
    "uni-boundary": (
        rbc.create_uni_barrier_certificate_with_boundary,
        nfr.create_uni_barrier_certificate_with_boundary,
        {},
        "uni",
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_barriers_match_rps_at_tight_tolerance(name, tight_cvxopt, monkeypatch):
    daqp = pytest.importorskip("daqp")
    captured = []
    solve = rbc._solve_qp

    def capture(n, vhat, a, b):  # rps's exact QP: min ||v - vhat||^2, a v <= b (v column-major)
        x, _, flag, _ = daqp.solve(
            np.eye(2 * n), -vhat.reshape(-1, order="F"), np.ascontiguousarray(a), b, np.full(b.shape, -1e30),
            primal_tol=1e-12, dual_tol=1e-12,
        )  # fmt: skip
        captured.append(np.reshape(x, (2, n), order="F") if flag == 1 else None)
        return solve(n, vhat, a, b)

    monkeypatch.setattr(rbc, "_solve_qp", capture)
    make_rps, make_nf, kw, kind = CASES[name]
    f_rps, f_nf = make_rps(**kw), make_nf(**kw)
    import inspect

    d = inspect.signature(make_rps).parameters.get("projection_distance")
    scale = np.array([1.0, d.default if d is not None else 1.0])
    rng = np.random.default_rng(list(CASES).index(name))
    worst, worst_exact, n_cmp, n_active = 0.0, 0.0, 0, 0
    for x, dxi in configs(rng, 100):
        nominal = dxi if kind == "si" else rtr.create_si_to_uni_dynamics()(dxi, x)
        state = x[:2] if kind == "si" else x
        captured.clear()
        ref, failed = run_rps(f_rps, nominal, state)
        if failed:
            continue
        exact = captured[0]
        if kind == "uni" and exact is not None:
            exact = rtr.create_si_to_uni_mapping(projection_distance=scale[1])[0](exact, x)
        ours = f_nf(nominal, state)
        assert ours.shape == ref.shape
        # Unicycles: omega = (lateral velocity) / projection_distance; compare velocities (m/s).
        diff = np.abs(ours - ref) * (scale[:, None] if kind == "uni" else 1.0)
        worst = max(worst, float(np.max(diff)))
        if exact is not None:
            d_exact = np.abs(ours - exact) * (scale[:, None] if kind == "uni" else 1.0)
            worst_exact = max(worst_exact, float(np.max(d_exact)))
        n_cmp += 1
        n_active += bool(np.max(np.abs(ref - nominal)) > 1e-3)
    assert n_cmp >= 90 and n_active >= 30, (n_cmp, n_active)
    print(
        f"{name}: max difference {worst:.3g} m/s to rps (cvxopt 1e-10), {worst_exact:.3g} m/s to DAQP on "
        f"rps's QP, over {n_cmp} cases ({n_active} with the barrier active)"
    )
    assert worst <= CVXOPT_ATOL and worst_exact <= EXACT_ATOL, (worst, worst_exact)


def test_uni_boundary_obstacles_match_rps(tight_cvxopt):
    f_rps = rbc.create_uni_barrier_certificate_with_boundary()
    f_nf = nfr.create_uni_barrier_certificate_with_boundary()
    rng = np.random.default_rng(5)
    worst, n_cmp = 0.0, 0
    for x, dxi in configs(rng, 40, n_max=8):
        obs = rng.uniform([-1.2, -0.8], [1.2, 0.8], size=(3, 2)).T
        keep = np.min(np.linalg.norm((x[:2].T[:, None] - obs.T[None]), axis=2), axis=0) > 0.25
        obs = obs[:, keep]
        dxu = rtr.create_si_to_uni_dynamics()(dxi, x)
        ref, failed = run_rps(f_rps, dxu, x, obs)
        if failed:
            continue
        worst = max(worst, float(np.max(np.abs(f_nf(dxu, x, obs) - ref) * np.array([[1.0], [0.03]]))))
        n_cmp += 1
    print(f"uni-boundary with obstacles: max difference {worst:.3g} m/s over {n_cmp} cases")
    assert n_cmp >= 30 and worst <= CVXOPT_ATOL, (n_cmp, worst)


def test_mappings_match_rps():
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(50):
        n = int(rng.integers(1, 30))
        x = np.vstack([rng.uniform(-1.5, 1.5, (2, n)), rng.uniform(-4, 4, n)])
        v = rng.normal(size=(2, n))
        d = float(rng.uniform(0.01, 0.1))
        a_rps, b_rps = rtr.create_si_to_uni_mapping(projection_distance=d)
        a_nf, b_nf = nfr.create_si_to_uni_mapping(projection_distance=d)
        c_rps, e_rps = rtr.create_uni_to_si_mapping(projection_distance=d)
        c_nf, e_nf = nfr.create_uni_to_si_mapping(projection_distance=d)
        g, lim = float(rng.uniform(0.5, 2)), float(rng.uniform(0, 4))
        dyn_rps = rtr.create_si_to_uni_dynamics(linear_velocity_gain=g, angular_velocity_limit=lim)
        dyn_nf = nfr.create_si_to_uni_dynamics(linear_velocity_gain=g, angular_velocity_limit=lim)
        pairs = [
            (a_rps(v, x), a_nf(v, x)),
            (b_rps(x), b_nf(x)),
            (c_rps(v, x), c_nf(v, x)),
            (e_rps(x, x[:2]), e_nf(x, x[:2])),
            (dyn_rps(v, x), dyn_nf(v, x)),
        ]
        for r, o in pairs:
            assert r.shape == o.shape
            worst = max(worst, float(np.max(np.abs(r - o), initial=0.0)))
    assert worst <= 1e-12, worst


def test_defaults_and_bad_input():
    import inspect

    for name in nfr.__all__:
        ours = inspect.signature(getattr(nfr, name))
        mod = rbc if "barrier" in name else rtr
        theirs = inspect.signature(getattr(mod, name))
        assert list(ours.parameters) == list(theirs.parameters), name
        for p in ours.parameters:
            a, b = ours.parameters[p].default, theirs.parameters[p].default
            assert (a is None and b is None) or a == b, (name, p)
    with pytest.raises(InputError, match="safety_radius"):
        nfr.create_si_barrier_certificate(safety_radius=-1)
    with pytest.raises(InputError, match="boundary_points"):
        nfr.create_si_barrier_certificate_with_boundary(boundary_points=[1, 0, 0, 1])
    with pytest.raises(InputError, match="dxi"):
        nfr.create_si_barrier_certificate()(np.zeros((3, 4)), np.zeros((2, 4)))
    with pytest.raises(InputError, match="projection_distance"):
        nfr.create_si_to_uni_mapping(projection_distance=0)
    one = np.array([[0.1], [0.2]])
    assert nfr.create_si_barrier_certificate()(one, np.zeros((2, 1))) is not None


def test_overlapping_start_moves_apart_where_rps_stops(tight_cvxopt):
    # Two robots 0.1 m apart (safety radius 0.15) driven towards each other: rps's QP is
    # infeasible at this speed limit (it warns and returns zeros); ours relaxes and separates.
    x = np.array([[-0.05, 0.05], [0.0, 0.0]])
    dxi = np.array([[0.1, -0.1], [0.0, 0.0]])
    _, failed = run_rps(rbc.create_si_barrier_certificate(magnitude_limit=1e-4), dxi, x)
    out = nfr.create_si_barrier_certificate(magnitude_limit=1e-4)(dxi, x)
    assert failed
    assert out[0, 0] < 0 < out[0, 1]  # robot 0 goes left, robot 1 right
    assert np.all(np.abs(out) <= 1e-4 * (1 + 1e-6))
