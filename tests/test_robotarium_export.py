"""Exported Robotarium experiments: the law agrees with newtonform's, the files import only
what the Robotarium offers, and the experiment runs clean in the Robotarium's own simulator.

The simulator (``rps`` 2.1.0) is vendored at ``../shared/vendor/robotarium_python_simulator``
(relative to the repository's parent); the tests that run it are skipped when it is absent.
The libraries the Robotarium offers are those of its ``libraries.txt`` (upstream
robotarium/robotarium_python_simulator; NumPy, SciPy, CVXOPT, Matplotlib, ...: not numba,
not newtonform).
"""

from __future__ import annotations

import ast
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import newtonform as nf
from _rps import RPS  # noqa: E402
from newtonform.cli import main
from newtonform.laws import make_law
from newtonform.robotarium import constants as C
from newtonform.robotarium.export import export_experiment, scale_to_arena

HAVE_RPS = (RPS / "rps" / "robotarium.py").is_file()
needs_rps = pytest.mark.skipif(not HAVE_RPS, reason=f"the Robotarium simulator rps is not vendored at {RPS}")
DEBUG_OK = "No errors or warnings in your simulation!"

#: Top-level modules an exported file may import: the standard library, the Robotarium's
#: libraries that the export uses or could use, rps itself and the exported law file.
ALLOWED = set(sys.stdlib_module_names) | {"numpy", "scipy", "cvxopt", "matplotlib", "rps", "formation_law"}


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(f"exported_{path.parent.name}_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _top_imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path.name} has a relative import"
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("formation", ["paper-triangle", "paper-parallelogram"])
@pytest.mark.parametrize("law", ["newton-robust", "gradient-squared", "gradient-distance"])
def test_the_exported_law_takes_newtonforms_step(tmp_path, formation, law):
    exp = export_experiment(formation, tmp_path, law=law)
    mod = _load(tmp_path / "formation_law.py")
    f = exp.formation
    ref_law = make_law(law, f)
    assert exp.law_gain == ref_law.gain
    fn = getattr(mod, exp.settings["law_function"])
    arr = np.asarray(f.template if law == "newton-robust" else f.distances, dtype=float)
    rng = np.random.default_rng(3)
    for lam in (exp.step_size, 10.0):  # moves capped at the step size, and not
        for _ in range(5):
            x = rng.uniform([-1.5, -0.9], [1.5, 0.9], size=(f.n_robots, 2))
            steps = np.full(f.n_robots, lam)
            want = ref_law.step(x[None], steps[None]).displacement[0]
            got = fn(x, steps, arr, np.asarray(f.adjacency, dtype=bool), exp.law_gain)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
            assert np.abs(want).max() > 1e-4  # a real move was compared


def test_the_exported_files_import_only_what_the_robotarium_offers(tmp_path):
    for barrier in ("si-with-boundary", "uni-with-boundary"):
        for mapping in ("projection", "dynamics"):
            out = tmp_path / f"{barrier}-{mapping}"
            exp = export_experiment("paper-triangle", out, barrier=barrier, mapping=mapping)
            for path in exp.files:
                imports = _top_imports(path)
                assert imports <= ALLOWED, f"{path.name} imports {sorted(imports - ALLOWED)}"
                assert not imports & {"newtonform", "numba"}
            assert "rps" in _top_imports(exp.main_script)


def test_the_formation_is_scaled_to_fit_the_arena():
    f, scale = scale_to_arena(nf.get_formation("paper-triangle"), 1.0)
    c = np.asarray(f.template)
    spread = np.sqrt(((c[:, None] - c[None]) ** 2).sum(-1))
    assert spread.max() == pytest.approx(1.0, abs=1e-12)
    assert scale == pytest.approx(1.0 / 6.0)
    np.testing.assert_allclose(
        np.asarray(f.distances), np.asarray(nf.get_formation("paper-triangle").distances) / 6
    )


def test_initial_poses_lie_inside_the_arena_and_apart(tmp_path):
    exp = export_experiment("paper-parallelogram", tmp_path, seed=5)
    p = exp.initial_conditions
    assert p.shape == (3, 6)
    x0, x1, y0, y1 = C.BOUNDARIES
    assert np.all((p[0] > x0 + 0.3) & (p[0] < x1 - 0.3) & (p[1] > y0 + 0.2) & (p[1] < y1 - 0.2))
    d = np.sqrt(((p[:2, :, None] - p[:2, None, :]) ** 2).sum(0)) + 10 * np.eye(6)
    assert d.min() >= exp.safety_radius


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(law="newton-pairwise"), "'law' parameter"),
        (dict(barrier="cubic"), "'barrier' parameter"),
        (dict(mapping="diffeo"), "'mapping' parameter"),
        (dict(size=2.5), "'size' parameter"),
        (dict(speed=0.3), "'speed' parameter"),
        (dict(size=0.3), "closest robots are 0.150 m apart"),
    ],
)
def test_bad_choices_are_refused_and_nothing_is_written(tmp_path, kwargs, match):
    with pytest.raises(nf.exceptions.InputError, match=match):
        export_experiment("paper-triangle", tmp_path / "out", **kwargs)
    assert not (tmp_path / "out").exists()


def test_a_3d_formation_is_refused(tmp_path):
    with pytest.raises(nf.exceptions.InputError, match="planar"):
        export_experiment(nf.get_formation("tetrahedron"), tmp_path)


def test_existing_files_are_kept_without_overwrite(tmp_path):
    export_experiment("paper-triangle", tmp_path, seed=1)
    before = (tmp_path / "main.py").read_text()
    with pytest.raises(nf.exceptions.InputError, match="already holds main.py"):
        export_experiment("paper-triangle", tmp_path, seed=2)
    assert (tmp_path / "main.py").read_text() == before
    export_experiment("paper-triangle", tmp_path, seed=2, overwrite=True)
    assert (tmp_path / "main.py").read_text() != before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["formation_law.py", "main.py"]


def test_cli_export_writes_the_experiment_and_refuses_in_one_line(tmp_path, capsys):
    out = tmp_path / "exp"
    assert main(["robotarium", "export", "--formation", "paper-triangle", "--output-dir", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["formation_law.py", "main.py"]
    assert "law newton-robust, barrier si-with-boundary, mapping projection" in capsys.readouterr().out
    text = (out / "main.py").read_text()
    assert "create_si_barrier_certificate_with_boundary(" in text and "create_si_to_uni_mapping(" in text
    assert main(["robotarium", "export", "--formation", "paper-triangle", "--output-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "already holds" in err


# ---------------------------------------------------------------- in the Robotarium's simulator
def _run_in_rps(directory: Path, *flags: str) -> tuple[str, np.ndarray]:
    """Run ``main.py --headless`` with only rps added to the path; newtonform and numba blocked."""
    final = directory / "final.txt"
    code = (
        "import sys, runpy\n"
        "for m in ('newtonform', 'numba'):\n"
        "    sys.modules[m] = None\n"
        f"sys.argv = ['main.py', '--headless', '--final-poses', {str(final)!r}, *{list(flags)!r}]\n"
        "runpy.run_path('main.py', run_name='__main__')\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONSTARTUP")}
    env.update(PYTHONPATH=str(RPS), MPLBACKEND="Agg")
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=directory, env=env, capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout, np.loadtxt(final)


def _shape_error(poses: np.ndarray, formation, ahead: float) -> float:
    """Max pair error of the points ``ahead`` of the final poses (3 x N), from scratch."""
    pts = poses[:2] + ahead * np.vstack([np.cos(poses[2]), np.sin(poses[2])])
    c = np.asarray(formation.template, dtype=float)
    want = np.sqrt(((c[:, None] - c[None]) ** 2).sum(-1))
    got = np.sqrt(((pts[:, :, None] - pts[:, None, :]) ** 2).sum(0))
    return float(np.abs(got - want).max())


@needs_rps
def test_clip_each_wheel_is_the_robotariums_threshold():
    sys.path.insert(0, str(RPS))
    try:
        from rps.robotarium import Robotarium
    finally:
        sys.path.remove(str(RPS))
    from newtonform.robotarium.formation_law import clip_each_wheel

    r = Robotarium(
        number_of_robots=1,
        show_figure=False,
        sim_in_real_time=False,
        skip_initialization=True,
        initial_conditions=np.zeros((3, 1)),
    )
    rng = np.random.default_rng(0)
    dxu = np.vstack([rng.uniform(-0.5, 0.5, 2000), rng.uniform(-12, 12, 2000)])
    want = r._threshold(dxu.copy())
    got = clip_each_wheel(
        dxu, wheel_radius=C.WHEEL_RADIUS, base_length=C.BASE_LENGTH, max_wheel_velocity=C.MAX_WHEEL_VELOCITY
    )
    assert np.abs(want - dxu).max() > 0.1  # many commands were clipped
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert (r.TIME_STEP, r.BASE_LENGTH, r.WHEEL_RADIUS, r.MAX_LINEAR_VELOCITY) == (
        C.TIME_STEP,
        C.BASE_LENGTH,
        C.WHEEL_RADIUS,
        C.MAX_LINEAR_VELOCITY,
    )
    assert tuple(r.BOUNDARIES) == C.BOUNDARIES
    assert (r.COLLISION_DIAMETER, r.COLLISION_OFFSET) == (C.COLLISION_DIAMETER, C.COLLISION_OFFSET)


#: Metres: the final max pair error of the law's points that counts as formed.
FORMED = 0.02


@needs_rps
def test_the_exported_experiment_forms_in_rps_without_errors_quick(tmp_path):
    """From the initial poses directly (rps's ``skip_initialization``)."""
    exp = export_experiment("paper-triangle", tmp_path, law="newton-robust")
    out, poses = _run_in_rps(tmp_path, "--skip-initialization")
    assert DEBUG_OK in out, out
    assert _shape_error(poses, exp.formation, 0.05) < FORMED
    x0, x1, y0, y1 = C.BOUNDARIES
    assert np.all((poses[0] > x0) & (poses[0] < x1) & (poses[1] > y0) & (poses[1] < y1))


@needs_rps
@pytest.mark.slow
@pytest.mark.parametrize(
    "formation, law, seed",
    [
        ("paper-triangle", "newton-robust", 0),
        ("paper-triangle", "gradient-squared", 0),
        ("paper-parallelogram", "newton-robust", 0),
        # from seed 0's start gradient-squared drives robots 0 and 3 head-on through each
        # other and rps's barrier holds them there (docs/robotarium.md); seed 1 forms
        ("paper-parallelogram", "gradient-squared", 1),
    ],
)
def test_the_exported_experiment_forms_in_rps_without_errors(tmp_path, formation, law, seed):
    """The whole experiment, as the Robotarium runs it: rps first drives the robots to the
    initial poses, then the formation forms; ``r.debug()`` reports no error or warning."""
    exp = export_experiment(formation, tmp_path, law=law, seed=seed)
    out, poses = _run_in_rps(tmp_path)
    assert DEBUG_OK in out, out
    assert _shape_error(poses, exp.formation, 0.05) < FORMED


def test_cli_help_starts_without_the_heavy_libraries():
    heavy = ("numba", "dask", "pandas", "matplotlib", "scipy")
    code = (
        "import sys\nfrom newtonform.cli import main\n"
        "try:\n    main(['robotarium', 'export', '--help'])\nexcept SystemExit:\n    pass\n"
        f"print([m for m in {heavy!r} if m in sys.modules])"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "--barrier" in r.stdout
    assert r.stdout.strip().splitlines()[-1] == "[]"
