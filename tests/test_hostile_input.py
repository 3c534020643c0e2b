"""Hostile input: every refusal is exit code 2, one line on stderr, no traceback, nothing written.

Each case writes its inputs into ``tmp_path``, runs ``newtonform.cli.main`` in-process and checks
that the command refused with exactly one line and left no new file or directory behind. The
output directory of every case is ``tmp_path / "out"`` (or a file inside it).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import newtonform as nf
from newtonform.cli import main

BINARY = b"\x89PNG\r\n\x1a\n\xff\xfe\x00\x00\xc3\x28\xa0\xa1"
TRIANGLE = "points: [[0, 0], [1, 0], [0.5, 0.8]]\n"
CSV3 = "x1,x2\n0,0\n1,0\n0,1\n"
WORLD = "obstacles:\n  - type: circle\n    center: [5, 5]\n    radius: 1\n"

DEEP = "[" * 40 + "]" * 40
HUGE_YAML = "# " + "x" * (17 * 2**20) + "\n" + TRIANGLE  # above the 16 MiB input-file limit
CLOSE3 = "x1,x2\n0,0\n0.01,0\n3,3\n"  # robots 0 and 1 overlap with radius 0.1
PATH = "waypoints: [[0, 0], [5, 5]]\n"
CFG = "methods: [newton-pairwise]\nformations: [polygon-3]\n"
CBF = ("--safety", "cbf", "--robot-radius", "0.01")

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
    # -- issue 22: every range checked where it enters ------------------------------------------
    ("sim-n-faces-huge", {}, sim(*CBF, "--n-faces", "99999999999999999999999999")),
    ("sim-n-faces-big", {}, sim(*CBF, "--n-faces", "2147483647")),
    ("sim-max-sweeps-huge", {}, sim(*CBF, "--max-sweeps", "99999999999999999999999999")),
    ("sweep-max-sweeps-huge", {}, sweep(*CBF, "--max-sweeps", "99999999999999999999999999")),
    ("sweep-n-faces-huge", {}, sweep(*CBF, "--n-faces", "99999999999999999999999999")),
    ("sim-omega-n-huge", {}, sim("--vehicle", "double-integrator", "--omega-n", "1e308")),
    ("sim-omega-n-1e26", {}, sim("--vehicle", "double-integrator", "--omega-n", "1e26")),
    ("sim-omega-n-unstable", {}, sim("--vehicle", "double-integrator", "--omega-n", "1.5")),
    (
        "sim-omega-n-time-step",
        {},
        sim("--vehicle", "double-integrator", "--omega-n", "0.5", "--time-step", "2"),
    ),  # fmt: skip
    ("sim-noise-huge", {}, sim("--noise-std", "1e308")),
    ("sim-range-noise-huge", {}, sim("--range-noise-std", "1e308")),
    ("sim-gain-huge", {}, sim("--gain", "1e308", "--method", "consensus")),
    ("sim-look-ahead-huge", {}, sim("--vehicle", "unicycle", "--look-ahead", "1e308")),
    ("sim-tracking-gain-huge", {}, sim("--tracking-gain", "1e308")),
    ("sim-max-speed-huge-int", {}, sim("--vehicle", "unicycle", "--max-speed", "9" * 400)),
    ("sim-delay-steps-overflow", {}, sim("--delay-steps", "99999999999999999999999999")),
    ("sim-seed-huge", {}, sim("--seed", "99999999999999999999999999")),
    ("sim-window-huge", {}, sim("--window", "99999999999999999999999999")),
    ("sim-record-every-huge", {}, sim("--record-every", "99999999999999999999999999")),
    ("sim-tolerance-huge", {}, sim("--tolerance", "1e308")),
    ("sweep-trials-overflow", {}, sweep("--trials", "99999999999999999999999999")),
    ("sweep-seed-overflow", {}, sweep("--seed", "99999999999999999999999999")),
    ("sweep-noise-huge", {}, sweep("--noise-std", "0,1e308")),
    ("sweep-sensing-radius-minus-inf", {}, sweep("--sensing-radius", "-inf")),
    ("sweep-sensing-radius-nan", {}, sweep("--sensing-radius", "5,nan")),
    (
        "sweep-config-noise-huge",
        {"c.yaml": CFG + "noise_std: [1.0e308]\n"},
        SWEEP[:1] + ["--config", "{tmp}/c.yaml", "--results", "{out}"],
    ),
    ("nav-max-steps-overflow", {}, nav("--max-steps", "99999999999999999999999999")),
    ("nav-tol-huge", {}, nav("--tolerance", "1e308")),
    (
        "report-failed-overflow",
        {"r/.keep": ""},
        ["report", "{tmp}/r", "--failed-examples", "9" * 30, "-o", "{out}"],
    ),
    # -- issue 22: output paths and navigate targets ---------------------------------------------
    ("sim-out-empty", {}, SIM[:-1] + [""]),
    ("sim-out-blank", {}, SIM[:-1] + ["  "]),
    ("nav-out-empty", {}, NAV[:-1] + [""]),
    ("sweep-results-empty", {}, SWEEP[:-1] + [""]),
    ("reproduce-out-empty", {}, ["reproduce", "--output-dir", ""]),
    ("nav-targets-trailing-empty", {}, nav("--targets", "1,1;2,3;")),
    ("nav-targets-middle-empty", {}, nav("--targets", "1,1;;2,3")),
    ("nav-targets-huge-three", {}, nav("--targets", "1e200,1;2,3;3,8")),
    (
        "nav-targets-overflow-poly",
        {},
        nav("--targets", ";".join(f"{5 * k}e28,{k % 3}" for k in range(1, 15))),
    ),
    # -- issue 22: animate -----------------------------------------------------------------------
    ("anim-dpi-overflow", {"run/.keep": ""}, ["animate", "{tmp}/run", "--dpi", "1" + "0" * 26]),
    ("anim-dpi-100000", {"run/.keep": ""}, ["animate", "{tmp}/run", "--dpi", "100000"]),
    ("anim-fps-huge", {"run/.keep": ""}, ["animate", "{tmp}/run", "--fps", "99999999999999999999"]),
    ("anim-radius-huge", {"run/.keep": ""}, ["animate", "{tmp}/run", "--robot-radius", "1e308"]),
    ("anim-frames-huge", {"run/.keep": ""}, ["animate", "{tmp}/run", "--max-frames", "9" * 30]),
    ("anim-output-empty", {"run/.keep": ""}, ["animate", "{tmp}/run", "--output", ""]),
    # -- issue 22: input files read safely -------------------------------------------------------
    ("sim-form-deep", form("points: " + DEEP + "\n"), sim(formation="{tmp}/f.yaml")),
    (
        "sim-form-deep-block",
        form("a:\n" + "".join(" " * k + "b:\n" for k in range(1, 60))),
        sim(formation="{tmp}/f.yaml"),
    ),
    ("sim-world-deep", {"w.yaml": "obstacles: " + DEEP + "\n"}, sim("--world", "{tmp}/w.yaml")),
    ("sim-path-deep", {"p.yaml": "waypoints: " + DEEP + "\n"}, sim("--path", "{tmp}/p.yaml")),
    (
        "sweep-config-deep",
        {"c.yaml": CFG + "trials: " + DEEP + "\n"},
        SWEEP[:1] + ["--config", "{tmp}/c.yaml", "--results", "{out}"],
    ),
    ("formations-deep", form("points: " + DEEP + "\n"), ["formations", "--check", "{tmp}/f.yaml"]),
    ("sim-form-too-large", form(HUGE_YAML), sim(formation="{tmp}/f.yaml")),
    ("sim-world-too-large", {"w.yaml": HUGE_YAML}, sim("--world", "{tmp}/w.yaml")),
    ("formations-too-large", form(HUGE_YAML), ["formations", "--check", "{tmp}/f.yaml"]),
    ("sim-form-points-twice", form(TRIANGLE + TRIANGLE), sim(formation="{tmp}/f.yaml")),
    ("sim-form-name-twice", form("name: a\n" + TRIANGLE + "name: b\n"), sim(formation="{tmp}/f.yaml")),
    ("formations-points-twice", form(TRIANGLE + TRIANGLE), ["formations", "--check", "{tmp}/f.yaml"]),
    (
        "sim-world-radius-twice",
        {"w.yaml": WORLD + "    radius: 2\n"},
        sim("--world", "{tmp}/w.yaml"),
    ),  # fmt: skip
    ("sim-world-obstacles-twice", {"w.yaml": WORLD + WORLD}, sim("--world", "{tmp}/w.yaml")),
    ("sim-path-waypoints-twice", {"p.yaml": PATH + PATH}, sim("--path", "{tmp}/p.yaml")),
    (
        "sweep-config-trials-twice",
        {"c.yaml": CFG + "trials: 1\ntrials: 2\n"},
        ["sweep", "--config", "{tmp}/c.yaml", "--results", "{out}"],
    ),  # fmt: skip
    (
        "sim-world-bowtie",
        {"w.yaml": "dim: 2\nobstacles:\n  - type: polygon\n    vertices: [[0, 0], [1, 1], [1, 0], [0, 1]]\n"},
        sim("--world", "{tmp}/w.yaml"),
    ),  # fmt: skip
    # -- issue 22: starts, geometry and the four decisions ---------------------------------------
    ("sim-init-too-large", {"x.csv": CSV3 + "0,0\n" * (9 * 2**20)}, sim("--init", "{tmp}/x.csv")),
    ("sim-init-with-box", {"x.csv": CSV3}, sim("--init", "{tmp}/x.csv", "--box", "5")),
    ("sim-speed-no-path", {}, sim("--formation-speed", "0.001")),
    (
        "sim-speed-above-step",
        {"p.yaml": PATH},
        sim("--path", "{tmp}/p.yaml", "--formation-speed", "0.5", "--step-size", "0.01"),
    ),  # fmt: skip
    # -- issue 23: typos -------------------------------------------------------------------------
    ("sim-typo-formation", {}, ["simulate", "--formaton", "polygon-3", "--output-dir", "{out}"]),
    ("sim-typo-noise", {}, sim("--nois-std", "1")),
    ("sweep-typo-trials", {}, sweep("--trails", "1")),
    ("debug-only", {}, ["--debug"]),
]


#: What the one line must say, for the cases whose refusal could otherwise pass for another reason.
EXPECT = {
    "sim-n-faces-huge": "--n-faces must be an integer in [3, 1000]",
    "sim-max-sweeps-huge": "--max-sweeps must be an integer in [1, 2147483647]",
    "sim-omega-n-huge": "--omega-n must be a number in (0, 1e+30]",
    "sim-omega-n-unstable": "--omega-n times the time step must be below 1",
    "sim-omega-n-time-step": "omega_n x time_step = 1",
    "sim-noise-huge": "--noise-std must be a number in [0, 1e+30]",
    "sim-gain-huge": "--gain must be a number in (0, 1e+30]",
    "sim-look-ahead-huge": "--look-ahead must be a number in (0, 1e+30]",
    "sim-max-speed-huge-int": "--max-speed must be a number in (0, 1e+30] or inf",
    "sweep-sensing-radius-nan": "--sensing-radius must be a number in (0, 1e+30] or inf",
    "sweep-config-noise-huge": "must be a number in [0, 1e+30]",
    "sim-out-empty": "--output-dir: must be a path",
    "nav-targets-trailing-empty": "point 3 of 3 is empty",
    "nav-targets-huge-three": "--targets must have coordinates of magnitude at most 1e+30",
    "nav-targets-overflow-poly": "the polynomials of the target function overflow",
    "anim-dpi-100000": "--dpi: must be an integer in [10, 300]",
    "anim-radius-huge": "--robot-radius: must be a number in (0, 1e+30]",
    "sim-form-deep": "nests lists or mappings deeper than 32 levels",
    "sim-form-deep-block": "nests lists or mappings deeper than 32 levels",
    "sweep-config-deep": "nests lists or mappings deeper than 32 levels",
    "formations-deep": "nests lists or mappings deeper than 32 levels",
    "sim-form-too-large": "larger than the limit of 16 MiB",
    "sim-world-too-large": "larger than the limit of 16 MiB",
    "sim-form-points-twice": "repeats the key 'points' at line 2 (first at line 1)",
    "sim-world-radius-twice": "repeats the key 'radius' at line 5 (first at line 4)",
    "sim-world-obstacles-twice": "repeats the key 'obstacles'",
    "sweep-config-trials-twice": "repeats the key 'trials' at line 4",
    "sim-world-bowtie": "the polygon crosses itself",
    "sim-init-too-large": "more than the 16,777,216 its positions can need",
    "sim-init-with-box": "--box: init and box are alternatives",
    "sim-speed-no-path": "--formation-speed moves the reference along a path: give --path too",
    "sim-speed-above-step": "--formation-speed must be at most the step size 0.01",
    "sim-typo-formation": "did you mean --formation?",
    "sim-typo-noise": "did you mean --noise-std?",
    "sweep-typo-trials": "did you mean --trials?",
}


def _tree(root):
    return {p.relative_to(root) for p in root.rglob("*")}


@pytest.mark.parametrize(("case", "files", "argv"), CASES, ids=[c[0] for c in CASES])
def test_hostile_input_is_refused_cleanly(tmp_path, capsys, case, files, argv):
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
    assert EXPECT.get(case, "") in err, err


def test_the_corpus_is_large():
    assert len(CASES) >= 270
    assert len({c[0] for c in CASES}) == len(CASES)
    assert set(EXPECT) <= {c[0] for c in CASES}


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


# -- issue 22 and 23: what the refusals say, and the inputs that must be accepted -------------------


def _refusal(capsys, argv) -> str:
    """The one stderr line of a refused command (exit 2, no traceback)."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err.strip()


def test_every_declared_option_is_finite_and_bounded():
    """The bound is part of the declaration: no registered option accepts an overflowing value."""
    from newtonform.exceptions import ParameterError
    from newtonform.options import MAX_FLOAT, MAX_INT, Option
    from newtonform.pipeline import option_table

    numbers = [(n, o) for n, (_, o) in option_table().items() if o.type in (float, int)]
    assert len(numbers) >= 20
    for name, opt in numbers:
        huge = "1e308" if opt.type is float else "9" * 30
        for text in (huge, "-" + huge, "nan", "9" * 400):
            with pytest.raises(ParameterError, match=opt.flag):
                opt.parse(text)
        with pytest.raises(ParameterError, match=f"'{name}' option of here"):
            opt.check(1e308 if opt.type is float else 10**30, "here")
        assert opt.parse("inf") == float("inf") if opt.allow_inf else True
    # a new option with no range at all is still bounded
    bare = Option("x", float, 0.0, "")
    assert bare.check(-MAX_FLOAT, "w") == -MAX_FLOAT and bare.check(MAX_FLOAT, "w") == MAX_FLOAT
    for bad in (MAX_FLOAT * 1.0001, float("inf"), float("nan"), 1 + 2j, "1", True):
        with pytest.raises(ParameterError):
            bare.check(bad, "w")
    count = Option("n", int, 0, "")
    assert count.check(MAX_INT, "w") == MAX_INT
    with pytest.raises(ParameterError, match=r"must be an integer in \[-2147483647, 2147483647\]"):
        count.check(MAX_INT + 1, "w")


def test_the_library_checks_use_the_same_template():
    from newtonform._validation import check_float, check_int
    from newtonform.exceptions import ParameterError
    from newtonform.options import Option

    opt = Option("step_size", float, 0.01, "", low=0.0, low_open=True)
    for value in (-1.0, 1e31, float("inf")):
        with pytest.raises(ParameterError) as lib:
            check_float(value, "step_size", "simulate", low=0.0, low_open=True)
        with pytest.raises(ParameterError) as decl:
            opt.check(value, "simulate", noun="parameter")
        assert str(lib.value) == str(decl.value)
    with pytest.raises(ParameterError) as err:
        check_int(10**12, "n_steps", "simulate", low=0)
    assert err.value.render(lambda n: "--steps") == (
        "--steps must be an integer in [0, 2147483647]. Got 1000000000000 instead."
    )


@pytest.mark.parametrize(
    "axis", [["--sensing-radius", "inf"], ["--sensing-radius", "5,inf"], ["--config", "{tmp}/c.yaml"]]
)
def test_an_infinite_sensing_radius_sweeps_and_resumes(tmp_path, capsys, axis):
    """Issue 22 item 1: inf (the default, "no limit") is hashed and written into the manifest."""
    import json

    (tmp_path / "c.yaml").write_text(CFG + "trials: 1\nn_steps: 2\nsensing_radius: [5, .inf]\n")
    base = [a.format(out=tmp_path / "out") for a in SWEEP]
    if axis[0] == "--config":
        base = ["sweep", "--workers", "0", "--results", str(tmp_path / "out")]
    argv = base + [a.format(tmp=tmp_path) for a in axis]
    assert main(argv) == 0, capsys.readouterr().err
    spec = json.loads((tmp_path / "out" / "_sweep.json").read_text())["spec"]
    if axis[1] == "inf":  # the default alone: the sweep without the axis (docs/input-checks.md)
        assert "sensing_radius" not in spec
    else:
        assert spec["sensing_radius"] == [5.0, "inf"]
    capsys.readouterr()
    assert main(argv) == 0  # the resume recognises its own sweep
    assert "0 run now" in capsys.readouterr().out


def test_a_default_written_out_is_the_same_sweep(tmp_path, capsys):
    """Decision: ``--weighting error`` (the default) resumes the sweep run without it."""
    argv = [a.format(out=tmp_path / "out") for a in SWEEP]
    assert main(argv) == 0
    capsys.readouterr()
    assert main(argv + ["--weighting", "error", "--sensing", "standard", "--noise-std", "0"]) == 0
    assert "0 run now, 1 already there" in capsys.readouterr().out
    err = _refusal(capsys, argv + ["--weighting", "sum"])
    assert "different sweep" in err


def test_unstable_omega_n_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "out"
    err = _refusal(
        capsys, [a.format(out=out) for a in sim("--vehicle", "double-integrator", "--omega-n", "1e26")]
    )
    assert not out.exists()
    assert "--omega-n times the time step must be below 1" in err and "procrustes" not in err
    argv = [a.format(out=out) for a in sim("--vehicle", "double-integrator", "--omega-n", "0.99")]
    assert main(argv) == 0  # just below the bound runs
    assert (out / "summary.json").exists()


def test_refusals_name_the_flag_and_the_key(tmp_path, capsys):
    """Issue 23 items 4, 5, 7, 8 and issue 22 items 10, 11: what the one line says."""
    out = str(tmp_path / "out")
    f = tmp_path / "f.yaml"
    f.write_text(TRIANGLE + "edges: [[0, 1], [1, 5]]\n")
    assert "key 'edges': edge [1, 5]" in _refusal(capsys, ["formations", "--check", str(f)])
    f.write_text(TRIANGLE + "edges: [[0, 1]]\n")
    assert "key 'edges': robot 2 has no edge" in _refusal(capsys, ["formations", "--check", str(f)])
    f.write_text("name: a\n" + TRIANGLE + "name: b\n")
    assert "repeats the key 'name' at line 3 (first at line 1)" in _refusal(
        capsys, ["formations", "--check", str(f)]
    )
    nav_err = _refusal(capsys, ["navigate", "--targets", "1,1;1,3", "--output-dir", out])
    assert "Z_1 [1.0, 1.0] and Z_2 [1.0, 3.0]" in nav_err
    assert "point 3 of 3 is empty" in _refusal(
        capsys, ["navigate", "--targets", "1,1;2,3;", "--output-dir", out]
    )
    assert "did you mean --formation?" in _refusal(
        capsys, ["simulate", "--formaton", "x", "--output-dir", out]
    )
    assert "did you mean --noise-std?" in _refusal(
        capsys, [a.format(out=out) for a in sim("--nois-std", "1")]
    )
    bare = _refusal(capsys, [])
    assert bare.startswith("usage: newtonform") and "newtonform --help" in bare
    err = _refusal(capsys, [a.format(out=out) for a in sim("--gain", "1")])
    assert "takes no option --gain; its options are: --weighting, --singular-tol" in err
    err = _refusal(capsys, [a.format(out=out) for a in sim("--gain-rule", "x", "--method", "consensus")])
    assert err.startswith("newtonform: error: --gain-rule must be one of") and "gain_rule" not in err
    w = tmp_path / "w.yaml"
    w.write_text("dim: 2\nobstacles:\n  - type: polygon\n    vertices: [[0, 0], [1, 1], [1, 0], [0, 1]]\n")
    assert "the polygon crosses itself" in _refusal(
        capsys, [a.format(out=out) for a in sim("--world", str(w))]
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("bad", ["complex", "text"])
def test_the_library_refuses_complex_and_text_positions(bad):
    import numpy as np

    import newtonform as nf
    from newtonform.stream import FormationController

    f = nf.get_formation("polygon-3")
    x0 = nf.random_initial_positions(f, rng=0)
    x = x0 + 1j if bad == "complex" else x0.astype(str)
    word = "complex numbers" if bad == "complex" else "text"
    calls = [
        lambda: nf.simulate(f, x, n_steps=1),
        lambda: nf.simulate_batch(f, x[None], n_steps=1),
        lambda: FormationController(f).step(x),
        lambda: nf.Formation.from_points(x),
    ]
    for call in calls:
        with pytest.raises(nf.InputError, match=f"must hold real numbers; it holds {word}"):
            call()
    assert np.isrealobj(x0)


def test_a_huge_broadcast_start_is_refused_up_front():
    import numpy as np

    import newtonform as nf

    f = nf.get_formation("polygon-3")
    x0 = nf.random_initial_positions(f, rng=0)
    for dtype in (float, int):
        big = np.broadcast_to(x0.astype(dtype), (10**13, 3, 2))  # a view: 480 TB if copied
        with pytest.raises(nf.InputError, match="10000000000000 trial"):
            nf.simulate_batch(f, big, n_steps=1)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A finished two-step 2-D run directory (what ``newtonform animate`` reads)."""
    d = tmp_path_factory.mktemp("run")
    assert main([a.format(out=d) for a in SIM]) == 0
    return d


def test_animate_refuses_what_simulate_refuses(run_dir, tmp_path, capsys):
    capsys.readouterr()
    w = tmp_path / "w3.yaml"
    w.write_text("dim: 3\nobstacles:\n  - type: sphere\n    center: [5, 5, 5]\n    radius: 1\n")
    before = {p.name for p in run_dir.iterdir()}
    err = _refusal(capsys, ["animate", str(run_dir), "--world", str(w), "--output", str(tmp_path / "a.gif")])
    assert "the world is 3-D but the run" in err
    err = _refusal(capsys, ["animate", str(run_dir), "--output", str(run_dir / "summary.json" / "x.gif")])
    assert "summary.json' is not a directory" in err
    assert {p.name for p in run_dir.iterdir()} == before and not (tmp_path / "a.gif").exists()


def test_an_animation_creates_its_missing_parent_directories(run_dir, tmp_path, capsys):
    """Decision: like an output directory, the parents of --output / --animation are created."""
    out = tmp_path / "new" / "dir" / "a.gif"
    assert main(["animate", str(run_dir), "--output", str(out), "--max-frames", "2", "--dpi", "20"]) == 0
    assert out.stat().st_size > 0


def test_overlapping_starts_are_accepted_and_the_filter_separates_them(tmp_path):
    """Robots that start overlapping are no hostile input: the cbf filter's relaxed rows part them."""
    (tmp_path / "x.csv").write_text(CLOSE3)
    out = tmp_path / "run"
    argv = ["simulate", "--formation", "polygon-3", "--steps", "60", "--no-figures", "--output-dir", str(out)]
    argv += ["--init", str(tmp_path / "x.csv"), "--robot-radius", "0.1", "--safety", "cbf"]
    assert main(argv) == 0
    x = nf.Trajectory.load(out / "trajectory.npz").positions
    gap = np.linalg.norm(x[:, 0] - x[:, 1], axis=-1)
    assert gap[0] < 0.2 and gap[-1] >= 0.2 * (1 - 1e-9)  # overlapping at the start, apart at the end
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_filter_relaxed"] > 0 and summary["n_filter_stops"] == 0
