"""Hostile input: every refusal is exit code 2, one line on stderr, no traceback, nothing written.

Each case writes its inputs into ``tmp_path``, runs ``newtonform.cli.main`` in-process and checks
that the command refused with exactly one line and left no new file or directory behind. The
output directory of every case is ``tmp_path / "out"`` (or a file inside it).
"""

from __future__ import annotations

import pytest

from newtonform.cli import main

BINARY = b"\x89PNG\r\n\x1a\n\xff\xfe\x00\x00\xc3\x28\xa0\xa1"
TRIANGLE = "points: [[0, 0], [1, 0], [0.5, 0.8]]\n"
CSV3 = "x1,x2\n0,0\n1,0\n0,1\n"
WORLD = "obstacles:\n  - type: circle\n    center: [5, 5]\n    radius: 1\n"

SIM = ["simulate", "--formation", "polygon-3", "--steps", "2", "--no-figures", "--output-dir", "{out}"]
SWEEP = ["sweep", "--methods", "newton-pairwise", "--formations", "polygon-3", "--trials", "1",
         "--steps", "2", "--workers", "0", "--results", "{out}"]  # fmt: skip
NAV = ["navigate", "--max-steps", "3", "--output-dir", "{out}"]


def sim(*extra, formation=None):
    argv = list(SIM)
    if formation is not None:
        argv[2] = formation
    return argv + list(extra)


def sweep(*extra):
    return SWEEP + list(extra)


def nav(*extra):
    return NAV + list(extra)


def form(text):
    return {"f.yaml": text}


# (id, files written into tmp_path, argv with {tmp} and {out} placeholders)
CASES = [
    # -- simulate: step options ------------------------------------------------------------------
    ("sim-step-neg", {}, sim("--step-size", "-1")),
    ("sim-step-zero", {}, sim("--step-size", "0")),
    ("sim-step-nan", {}, sim("--step-size", "nan")),
    ("sim-step-inf", {}, sim("--step-size", "inf")),
    ("sim-step-text", {}, sim("--step-size", "abc")),
    ("sim-step-huge", {}, sim("--step-size", "1e300")),
    ("sim-steps-neg", {}, sim("--steps", "-1")),
    ("sim-steps-float", {}, sim("--steps", "1.5")),
    ("sim-steps-text", {}, sim("--steps", "many")),
    ("sim-steps-huge", {}, sim("--steps", "100000000000000")),
    ("sim-tol-zero", {}, sim("--tolerance", "0")),
    ("sim-tol-nan", {}, sim("--tolerance", "nan")),
    ("sim-window-zero", {}, sim("--window", "0")),
    ("sim-seed-neg", {}, sim("--seed", "-3")),
    ("sim-box-zero", {}, sim("--box", "0")),
    ("sim-box-huge", {}, sim("--box", "1e300")),
    ("sim-method-unknown", {}, sim("--method", "newton-triple")),
    # -- simulate: stage options -----------------------------------------------------------------
    ("sim-noise-neg", {}, sim("--noise-std", "-1")),
    ("sim-noise-nan", {}, sim("--noise-std", "nan")),
    ("sim-noise-text", {}, sim("--noise-std", "loud")),
    ("sim-range-noise-inf", {}, sim("--range-noise-std", "inf")),
    ("sim-loss-two", {}, sim("--loss-prob", "2")),
    ("sim-loss-neg", {}, sim("--loss-prob", "-0.1")),
    ("sim-update-nan", {}, sim("--update-prob", "nan")),
    ("sim-update-big", {}, sim("--update-prob", "1.5")),
    ("sim-delay-float", {}, sim("--delay-steps", "1.5")),
    ("sim-delay-neg", {}, sim("--delay-steps", "-1")),
    ("sim-delay-huge", {}, sim("--delay-steps", "100000000000")),
    ("sim-radius-zero", {}, sim("--sensing-radius", "0")),
    ("sim-radius-neg", {}, sim("--sensing-radius", "-2")),
    ("sim-robot-radius-neg", {}, sim("--robot-radius", "-1")),
    ("sim-robot-radius-big", {}, sim("--robot-radius", "5")),
    ("sim-weighting-bad", {}, sim("--weighting", "heavy")),
    ("sim-singular-neg", {}, sim("--singular-tol", "-1")),
    ("sim-gain-zero", {}, sim("--gain", "0", "--method", "consensus")),
    ("sim-gamma-two", {}, sim("--gamma", "2", "--safety", "cbf")),
    ("sim-margin-neg", {}, sim("--margin", "-1", "--safety", "cbf")),
    ("sim-qp-bad", {}, sim("--qp", "both", "--safety", "cbf")),
    ("sim-safety-unknown", {}, sim("--safety", "airbag")),
    ("sim-sensing-unknown", {}, sim("--sensing", "psychic")),
    ("sim-vehicle-unknown", {}, sim("--vehicle", "bicycle")),
    ("sim-schedule-unknown", {}, sim("--schedule", "sometimes")),
    ("sim-step-rule-unknown", {}, sim("--step-rule", "random")),
    ("sim-option-wrong-law", {}, sim("--weighting", "sum", "--method", "consensus")),
    ("sim-conflict-noise", {}, sim("--noise-std", "0.1", "--range-noise-std", "0.1")),
    ("sim-speed-neg", {}, sim("--formation-speed", "-1", "--safety", "cbf")),
    # -- simulate: formations --------------------------------------------------------------------
    ("sim-form-unknown", {}, sim(formation="hexadecagon")),
    ("sim-form-polygon-1", {}, sim(formation="polygon-1")),
    ("sim-form-polygon-huge", {}, sim(formation="polygon-1000000000")),
    ("sim-form-grid-huge", {}, sim(formation="grid-100000x100000")),
    ("sim-form-line-0", {}, sim(formation="line-0")),
    ("sim-form-missing", {}, sim(formation="{tmp}/nope.yaml")),
    ("sim-form-dir", {"d.yaml/x": ""}, sim(formation="{tmp}/d.yaml")),
    ("sim-form-empty", form(""), sim(formation="{tmp}/f.yaml")),
    ("sim-form-binary", {"f.yaml": BINARY}, sim(formation="{tmp}/f.yaml")),
    ("sim-form-bad-yaml", form("points: [[0, 0], [1"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-list", form("- 1\n- 2\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-unknown-key", form(TRIANGLE + "colour: red\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-both", form(TRIANGLE + "distances: [[0, 1], [1, 0]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-string-point", form("points: [[0, 0], [1, zero]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-bool-point", form("points: [[0, 0], [1, true]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-nan", form("points: [[0, 0], [1, .nan]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-inf", form("points: [[0, 0], [1, .inf]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-huge", form("points: [[0, 0], [1e200, 0]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-huge-str", form("points: [[0, 0], ['1e200', 0]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-coincide", form("points: [[0, 0], [0, 0]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-ragged", form("points: [[0, 0], [1]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-one", form("points: [[0, 0]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-dim-mismatch", form(TRIANGLE + "dim: 3\n"), sim(formation="{tmp}/f.yaml")),
    (
        "sim-form-dim-huge",
        form("distances: [[0, 1], [1, 0]]\ndim: 1000000000\n"),
        sim(formation="{tmp}/f.yaml"),
    ),  # fmt: skip
    ("sim-form-dim-zero", form("distances: [[0, 1], [1, 0]]\ndim: 0\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-dim-float", form("distances: [[0, 1], [1, 0]]\ndim: 2.5\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-dim-text", form("distances: [[0, 1], [1, 0]]\ndim: two\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-dist-asym", form("distances: [[0, 1], [2, 0]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-dist-neg", form("distances: [[0, -1], [-1, 0]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-dist-huge", form("distances: [[0, 1e300], [1e300, 0]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-dist-text", form("distances: [[0, a], [a, 0]]\n"), sim(formation="{tmp}/f.yaml")),
    (
        "sim-form-edge-float",
        form(TRIANGLE + "edges: [[0, 1.7], [1, 2], [0, 2]]\n"),
        sim(formation="{tmp}/f.yaml"),
    ),  # fmt: skip
    ("sim-form-edge-bool", form(TRIANGLE + "edges: [[0, true], [1, 2]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-edge-range", form(TRIANGLE + "edges: [[0, 3], [1, 2]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-edge-neg", form(TRIANGLE + "edges: [[0, -1], [1, 2]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-edge-self", form(TRIANGLE + "edges: [[0, 0], [1, 2]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-edge-triple", form(TRIANGLE + "edges: [[0, 1, 2]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-edge-text", form(TRIANGLE + "edges: [[0, b], [1, 2]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-edges-scalar", form(TRIANGLE + "edges: 5\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-lonely", form(TRIANGLE + "edges: [[0, 1]]\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-radius-neg", form(TRIANGLE + "robot_radius: -1\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-radius-text", form(TRIANGLE + "robot_radius: big\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-radius-big", form(TRIANGLE + "robot_radius: '1e1'\n"), sim(formation="{tmp}/f.yaml")),
    ("sim-form-name-int", form(TRIANGLE + "name: 5\n"), sim(formation="{tmp}/f.yaml")),
    # -- simulate: initial positions -------------------------------------------------------------
    ("sim-init-missing", {}, sim("--init", "{tmp}/nope.csv")),
    ("sim-init-dir", {"d.csv/x": ""}, sim("--init", "{tmp}/d.csv")),
    ("sim-init-empty", {"x.csv": ""}, sim("--init", "{tmp}/x.csv")),
    ("sim-init-binary", {"x.csv": BINARY}, sim("--init", "{tmp}/x.csv")),
    ("sim-init-rows", {"x.csv": "x1,x2\n0,0\n1,0\n"}, sim("--init", "{tmp}/x.csv")),
    ("sim-init-cols", {"x.csv": "x1,x2,x3\n0,0,0\n1,0,0\n0,1,0\n"}, sim("--init", "{tmp}/x.csv")),
    ("sim-init-text", {"x.csv": "x1,x2\n0,0\n1,a\n0,1\n"}, sim("--init", "{tmp}/x.csv")),
    ("sim-init-nan", {"x.csv": "x1,x2\n0,0\n1,nan\n0,1\n"}, sim("--init", "{tmp}/x.csv")),
    ("sim-init-huge", {"x.csv": "x1,x2\n0,0\n1e308,0\n0,1\n"}, sim("--init", "{tmp}/x.csv")),
    (
        "sim-single-huge",
        {"x.csv": "x1,x2\n0,0\n1e308,0\n0,1\n"},
        sim("--init", "{tmp}/x.csv", "--method", "newton-single"),
    ),  # fmt: skip
    ("sim-single-step-huge", {}, sim("--method", "newton-single", "--step-size", "1e300")),
    # -- simulate: world, path, animation --------------------------------------------------------
    ("sim-world-missing", {}, sim("--world", "{tmp}/nope.yaml")),
    ("sim-world-binary", {"w.yaml": BINARY}, sim("--world", "{tmp}/w.yaml")),
    ("sim-world-empty", {"w.yaml": ""}, sim("--world", "{tmp}/w.yaml")),
    ("sim-world-bad", {"w.yaml": "obstacles: 5\n"}, sim("--world", "{tmp}/w.yaml")),
    ("sim-world-dir", {"w.yaml/x": ""}, sim("--world", "{tmp}/w.yaml")),
    ("sim-path-missing", {}, sim("--path", "{tmp}/nope.yaml")),
    ("sim-path-binary", {"p.yaml": BINARY}, sim("--path", "{tmp}/p.yaml")),
    ("sim-path-bad", {"p.yaml": "waypoints: [[0, a]]\n"}, sim("--path", "{tmp}/p.yaml")),
    ("sim-anim-ext", {}, sim("--animation", "{out}/a.avi")),
    ("sim-out-is-file", {"outfile": "x"}, sim("--output-dir", "{tmp}/outfile")),
    ("sim-no-formation", {}, ["simulate", "--output-dir", "{out}"]),
    ("sim-unknown-flag", {}, sim("--colour", "red")),
    # -- sweep -----------------------------------------------------------------------------------
    ("sweep-no-methods", {}, ["sweep", "--formations", "polygon-3", "--results", "{out}"]),
    ("sweep-method-unknown", {}, sweep("--methods", "newton-triple")),
    ("sweep-form-unknown", {}, sweep("--formations", "hexadecagon")),
    ("sweep-sizes-huge", {}, sweep("--formations", "polygon-N", "--sizes", "200000")),
    ("sweep-sizes-one", {}, sweep("--formations", "polygon-N", "--sizes", "1")),
    ("sweep-sizes-text", {}, sweep("--formations", "polygon-N", "--sizes", "big")),
    ("sweep-trials-zero", {}, sweep("--trials", "0")),
    ("sweep-trials-neg", {}, sweep("--trials", "-5")),
    ("sweep-trials-huge", {}, sweep("--trials", "1000000000000")),
    ("sweep-trials-float", {}, sweep("--trials", "1.5")),
    ("sweep-steps-neg", {}, sweep("--steps", "-1")),
    ("sweep-step-sizes-nan", {}, sweep("--step-sizes", "nan")),
    ("sweep-step-sizes-neg", {}, sweep("--step-sizes", "0.1,-1")),
    ("sweep-step-sizes-huge", {}, sweep("--step-sizes", "1e300")),
    ("sweep-step-sizes-text", {}, sweep("--step-sizes", "fast")),
    ("sweep-boxes-inf", {}, sweep("--boxes", "inf")),
    ("sweep-boxes-zero", {}, sweep("--boxes", "0")),
    ("sweep-tol-neg", {}, sweep("--tolerance", "-1")),
    ("sweep-chunk-zero", {}, sweep("--chunk-size", "0")),
    ("sweep-window-neg", {}, sweep("--oscillation-window", "-1")),
    ("sweep-workers-neg", {}, sweep("--workers", "-1")),
    ("sweep-noise-neg", {}, sweep("--noise-std", "0,-1")),
    ("sweep-loss-two", {}, sweep("--loss-prob", "2")),
    ("sweep-delay-float", {}, sweep("--delay-steps", "1.5")),
    ("sweep-list-empty", {}, sweep("--noise-std", "0,,1")),
    ("sweep-scheduler-bad", {}, SWEEP[:-4] + ["--scheduler", "not a url", "--results", "{out}"]),
    ("sweep-config-missing", {}, ["sweep", "--config", "{tmp}/nope.yaml", "--results", "{out}"]),
    ("sweep-config-dir", {"c.yaml/x": ""}, ["sweep", "--config", "{tmp}/c.yaml", "--results", "{out}"]),
    ("sweep-config-binary", {"c.yaml": BINARY}, ["sweep", "--config", "{tmp}/c.yaml", "--results", "{out}"]),
    ("sweep-config-empty", {"c.yaml": ""}, ["sweep", "--config", "{tmp}/c.yaml", "--results", "{out}"]),
    (
        "sweep-config-bad-yaml",
        {"c.yaml": "methods: [a"},
        ["sweep", "--config", "{tmp}/c.yaml", "--results", "{out}"],
    ),  # fmt: skip
    (
        "sweep-config-unknown",
        {"c.yaml": "methods: [newton-pairwise]\nformations: [polygon-3]\ncolour: 1\n"},
        ["sweep", "--config", "{tmp}/c.yaml", "--results", "{out}"],
    ),  # fmt: skip
    (
        "sweep-config-text-step",
        {"c.yaml": "methods: [newton-pairwise]\nformations: [polygon-3]\nstep_sizes: [fast]\n"},
        ["sweep", "--config", "{tmp}/c.yaml", "--results", "{out}"],
    ),  # fmt: skip
    (
        "sweep-config-trials-text",
        {"c.yaml": "methods: [newton-pairwise]\nformations: [polygon-3]\ntrials: many\n"},
        ["sweep", "--config", "{tmp}/c.yaml", "--results", "{out}"],
    ),  # fmt: skip
    ("sweep-results-file", {"r": "x"}, SWEEP[:-1] + ["{tmp}/r"]),
    # -- report ----------------------------------------------------------------------------------
    ("report-missing", {}, ["report", "{tmp}/nope", "-o", "{out}"]),
    ("report-empty-dir", {"r/.keep": ""}, ["report", "{tmp}/r", "-o", "{out}"]),
    ("report-binary", {"r.parquet": BINARY}, ["report", "{tmp}/r.parquet", "-o", "{out}"]),
    ("report-empty-file", {"r.parquet": ""}, ["report", "{tmp}/r.parquet", "-o", "{out}"]),
    ("report-text", {"r.parquet": "hello"}, ["report", "{tmp}/r.parquet"]),
    ("report-conf-two", {"r/.keep": ""}, ["report", "{tmp}/r", "--confidence", "2", "-o", "{out}"]),
    ("report-conf-nan", {"r/.keep": ""}, ["report", "{tmp}/r", "--confidence", "nan", "-o", "{out}"]),
    ("report-conf-text", {}, ["report", "{tmp}/r", "--confidence", "high", "-o", "{out}"]),
    ("report-failed-neg", {"r/.keep": ""}, ["report", "{tmp}/r", "--failed-examples", "-1", "-o", "{out}"]),
    # -- reproduce -------------------------------------------------------------------------------
    ("reproduce-trials-zero", {}, ["reproduce", "--output-dir", "{out}", "--trials", "0"]),
    ("reproduce-trials-neg", {}, ["reproduce", "--output-dir", "{out}", "--trials", "-1"]),
    ("reproduce-trials-text", {}, ["reproduce", "--output-dir", "{out}", "--trials", "ten"]),
    ("reproduce-trials-huge", {}, ["reproduce", "--output-dir", "{out}", "--trials", "1000000000000"]),
    ("reproduce-no-out", {}, ["reproduce"]),
    # -- navigate --------------------------------------------------------------------------------
    ("nav-targets-text", {}, nav("--targets", "a,b")),
    ("nav-targets-ragged", {}, nav("--targets", "1,1;2")),
    ("nav-targets-empty", {}, nav("--targets", ";")),
    ("nav-targets-nan", {}, nav("--targets", "1,1;nan,2")),
    ("nav-targets-inf", {}, nav("--targets", "1,1;inf,2")),
    ("nav-targets-huge", {}, nav("--targets", "1,1;1e300,2")),
    ("nav-targets-same", {}, nav("--targets", "1,1;1,1")),
    ("nav-start-text", {}, nav("--start", "x,y")),
    ("nav-start-dim", {}, nav("--start", "1,2,3")),
    ("nav-start-huge", {}, nav("--start", "1e300,0")),
    ("nav-start-nan", {}, nav("--start", "nan,0")),
    ("nav-step-zero", {}, nav("--step-size", "0")),
    ("nav-step-nan", {}, nav("--step-size", "nan")),
    ("nav-step-huge", {}, nav("--step-size", "1e300")),
    ("nav-max-steps-neg", {}, nav("--max-steps", "-1")),
    ("nav-max-steps-huge", {}, nav("--max-steps", "100000000000", "--step-size", "1e-9")),
    ("nav-tol-zero", {}, nav("--tolerance", "0")),
    ("nav-out-is-file", {"outfile": "x"}, NAV[:-1] + ["{tmp}/outfile"]),
    # -- formations ------------------------------------------------------------------------------
    ("formations-unknown", {}, ["formations", "--check", "hexadecagon"]),
    ("formations-missing", {}, ["formations", "--check", "{tmp}/nope.yaml"]),
    ("formations-binary", {"f.yaml": BINARY}, ["formations", "--check", "{tmp}/f.yaml"]),
    ("formations-empty", form(""), ["formations", "--check", "{tmp}/f.yaml"]),
    ("formations-huge", form("points: [[0, 0], [1e200, 0]]\n"), ["formations", "--check", "{tmp}/f.yaml"]),
    (
        "formations-dim-huge",
        form("distances: [[0, 1], [1, 0]]\ndim: 1000000000\n"),
        ["formations", "--check", "{tmp}/f.yaml"],
    ),  # fmt: skip
    (
        "formations-edge-float",
        form(TRIANGLE + "edges: [[0, 1.7], [1, 2], [0, 2]]\n"),
        ["formations", "--check", "{tmp}/f.yaml"],
    ),  # fmt: skip
    ("formations-polygon-huge", {}, ["formations", "--check", "polygon-1000000000"]),
    ("formations-unknown-flag", {}, ["formations", "--bogus"]),
    # -- animate ---------------------------------------------------------------------------------
    ("anim-missing", {}, ["animate", "{tmp}/nope"]),
    ("anim-empty-dir", {"run/.keep": ""}, ["animate", "{tmp}/run"]),
    ("anim-file", {"run": "x"}, ["animate", "{tmp}/run"]),
    ("anim-binary-npz", {"run/trajectory.npz": BINARY}, ["animate", "{tmp}/run"]),
    ("anim-ext", {"run/.keep": ""}, ["animate", "{tmp}/run", "--output", "{out}/a.avi"]),
    ("anim-fps-zero", {"run/.keep": ""}, ["animate", "{tmp}/run", "--fps", "0"]),
    ("anim-frames-one", {"run/.keep": ""}, ["animate", "{tmp}/run", "--max-frames", "1"]),
    ("anim-dpi-text", {"run/.keep": ""}, ["animate", "{tmp}/run", "--dpi", "sharp"]),
    ("anim-trail-neg", {"run/.keep": ""}, ["animate", "{tmp}/run", "--trail", "-1"]),
    ("anim-radius-neg", {"run/.keep": ""}, ["animate", "{tmp}/run", "--robot-radius", "-1"]),
    (
        "anim-world-binary",
        {"run/.keep": "", "w.yaml": BINARY},
        ["animate", "{tmp}/run", "--world", "{tmp}/w.yaml"],
    ),  # fmt: skip
    # -- the command line itself -----------------------------------------------------------------
    ("no-command", {}, []),
    ("unknown-command", {}, ["fly"]),
]


def _tree(root):
    return {p.relative_to(root) for p in root.rglob("*")}


@pytest.mark.parametrize(("files", "argv"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_hostile_input_is_refused_cleanly(tmp_path, capsys, files, argv):
    for name, content in files.items():
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content, encoding="utf-8")
    before = _tree(tmp_path)
    args = [a.format(tmp=tmp_path, out=tmp_path / "out") for a in argv]
    code = main(args)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert _tree(tmp_path) == before


def test_the_corpus_is_large():
    assert len(CASES) >= 120
    assert len({c[0] for c in CASES}) == len(CASES)


def test_a_bad_scheduler_address_prints_one_line_at_exit(tmp_path):
    """No traceback of a half-built Dask client when the interpreter exits."""
    import subprocess
    import sys

    argv = [a.format(out=tmp_path / "out") for a in SWEEP[:-4]] + ["--scheduler", "not a url"]
    proc = subprocess.run(
        [sys.executable, "-m", "newtonform", *argv, "--results", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "not a url" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_edges_are_not_coerced():
    from newtonform import Formation
    from newtonform.exceptions import FormationError

    pts = [[0, 0], [1, 0], [0.5, 0.8]]
    for edges, words in [
        ([[0, 1.7], [1, 2]], "1.7"),
        ([[0, True], [1, 2]], "True"),
        ([[0, 3], [1, 2]], "0..2"),
        ([[1, 1], [0, 2]], "itself"),
        ([[0, 1, 2]], "pair"),
    ]:
        with pytest.raises(FormationError, match=words):
            Formation.from_points(pts, edges=edges)


def test_numeric_strings_in_formation_files(tmp_path):
    from newtonform import Formation

    p = tmp_path / "f.yaml"
    p.write_text("points: [['0', 0], [1e0, 0], [0.5, '8e-1']]\nrobot_radius: '1e-1'\ndim: '2'\n")
    f = Formation.from_file(p)
    assert f.n_robots == 3 and f.robot_radius == 0.1 and f.template[2, 1] == 0.8
