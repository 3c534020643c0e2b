"""The paper's section III simulations, reproduced and set beside its claims.

Three runs (N = 6, lambda = 0.01, complete graph, error weighting eq. 19):

* ``triangle-fixed``: paper-triangle, fixed step, 1400 steps (figs 3-6);
* ``triangle-adaptive``: the same start, adaptive step, 1400 steps (figs 7-8);
* ``parallelogram-adaptive``: paper-parallelogram, adaptive step (figs 9-11),
  3000 steps (the paper reports formation after about 1800).

The paper does not say where its random starts came from. Here start ``s`` is
``random_initial_positions(formation, rng=s)``: uniform in ``[0, 10]^2`` from
``numpy.random.default_rng(s)``, for ``s = 0..n_trials-1``, so that
``newtonform simulate --formation paper-triangle --seed s`` replays it. The
run shown in the figures is the first start, in seed order, on which the
fixed-step triangle (for both triangle runs) or the parallelogram converges;
the report says which and how often the others converge.

Besides figs 3-11 the report shows the paper's explanatory figures, fig. 1 (the
triangle's shape) and fig. 2 (each robot's moving targets, at the first step of the
shown triangle run), the navigation example of eq. 9-10 (the Newton path from
(2.5, 2) to the targets (1, 1), (2, 3), (3, 8)) and a GIF of each shown run
(:func:`newtonform.animation.save_animation`, thinned to :data:`ANIMATION_FRAMES`
frames). Each run directory ``runs/KEY`` also gets ``trajectory.npz``, so that
``newtonform animate runs/KEY`` works on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._atomic import staged_directory
from ._tolerances import DEFAULT_TOLERANCE
from ._version import __version__
from .io import write_json, write_trajectory_csv
from .metrics import batch_metrics, trajectory_metrics
from .shapes import get_formation
from .simulation import random_initial_positions, simulate, simulate_batch
from .trajectory import Trajectory

__all__ = [
    "PaperRun",
    "PAPER_RUNS",
    "RunOutcome",
    "run_paper_scenario",
    "reproduce_paper",
    "check_paper_memory",
]

STEP_SIZE = 0.01
#: Steps at the end of a run over which the oscillation amplitude is measured.
OSC_WINDOW = 200
#: Unconverged starts are continued for this many times the run's steps, to tell slow
#: convergence from a wrong final configuration.
EXTEND_FACTOR = 4
#: Frame budget and resolution of the shown runs' GIFs.
ANIMATION_FRAMES = 150
ANIMATION_DPI = 72
#: The navigation example of eq. 9-10 (the paper's targets, eq. 8, and the CLI's default start).
NAVIGATION_TARGETS = ((1.0, 1.0), (2.0, 3.0), (3.0, 8.0))
NAVIGATION_START = (2.5, 2.0)


@dataclass(frozen=True)
class PaperRun:
    """One of the paper's simulations.

    Attributes
    ----------
    key : str
    formation : str
    adaptive : bool
    n_steps : int
    figures : dict
        Figure kind (``paths``, ``final``, ``distances``, ``zoom``) to the paper's
        figure number it corresponds to.
    select_by : str
        Key of the run whose first converging start is shown.
    """

    key: str
    formation: str
    adaptive: bool
    n_steps: int
    figures: dict
    select_by: str


PAPER_RUNS = (
    PaperRun(
        "triangle-fixed",
        "paper-triangle",
        False,
        1400,
        {"paths": 3, "final": 4, "distances": 5, "zoom": 6},
        "triangle-fixed",
    ),
    PaperRun(
        "triangle-adaptive",
        "paper-triangle",
        True,
        1400,
        {"paths": None, "final": None, "distances": 7, "zoom": 8},
        "triangle-fixed",
    ),
    PaperRun(
        "parallelogram-adaptive",
        "paper-parallelogram",
        True,
        3000,
        {"paths": 9, "final": 10, "distances": 11, "zoom": None},
        "parallelogram-adaptive",
    ),
)


@dataclass
class RunOutcome:
    """Results of one paper run: the many seeded starts and the one shown."""

    run: PaperRun
    seeds: np.ndarray
    metrics: dict
    shown_seed: int
    shown: Trajectory
    #: Of the starts that had not converged, how many converge when the run goes on
    #: for EXTEND_FACTOR times as many steps again, and the others' final max errors.
    n_late: int = 0
    still_failed_errors: np.ndarray | None = None

    @property
    def success_fraction(self) -> float:
        return float(np.mean(self.metrics["converged"]))

    def converged_steps(self) -> np.ndarray:
        return self.metrics["convergence_step"][self.metrics["converged"]]


def _batch(run: PaperRun, x0: np.ndarray, n_steps: int, step_size, progress: bool):
    return simulate_batch(
        run.formation,
        x0,
        n_steps=n_steps,
        step_size=step_size,
        step_rule="adaptive" if run.adaptive else "fixed",
        weighting="error",
        record_every=None,
        tail=min(OSC_WINDOW, n_steps),
        progress=progress,
    )


def run_paper_scenario(
    run: PaperRun, *, n_trials: int = 100, shown_seed: int | None = None, progress: bool = False
) -> RunOutcome:
    """Run ``n_trials`` seeded starts of ``run`` and the shown one in full.

    ``shown_seed`` defaults to the first converging seed of this run.
    """
    seeds = np.arange(n_trials)
    f = get_formation(run.formation)
    x0 = np.stack([random_initial_positions(f, rng=int(s)) for s in seeds])
    label = f"{run.key}: {n_trials} starts" if progress else False
    batch = _batch(run, x0, run.n_steps, STEP_SIZE, label)
    m = batch_metrics(batch)
    failed = np.flatnonzero(~m["converged"])
    n_late, still = 0, np.zeros(0)
    if len(failed):
        # go on from where they stopped, with the step sizes they had reached
        more = _batch(
            run,
            batch.final_positions[failed],
            EXTEND_FACTOR * run.n_steps,
            batch.step_sizes[failed, -1],
            f"{run.key}: {len(failed)} unconverged, {EXTEND_FACTOR}x more steps" if progress else False,
        )
        ok = more.converged
        n_late, still = int(ok.sum()), more.final_max_error[~ok]
    if shown_seed is None:
        ok = np.flatnonzero(m["converged"])
        shown_seed = int(seeds[ok[0]]) if len(ok) else 0
    shown = simulate(
        f,
        random_initial_positions(f, rng=shown_seed),
        n_steps=run.n_steps,
        step_size=STEP_SIZE,
        step_rule="adaptive" if run.adaptive else "fixed",
        weighting="error",
        meta={"seed": shown_seed, "box": [0.0, 10.0], "version": __version__},
    )
    return RunOutcome(
        run=run,
        seeds=seeds,
        metrics=m,
        shown_seed=shown_seed,
        shown=shown,
        n_late=n_late,
        still_failed_errors=still,
    )


def check_paper_memory(n_trials: int) -> None:
    """Refuse ``n_trials`` seeded starts per run whose batches would not fit in the memory available now.

    Each batch keeps, per trial, the first and last positions, the error of every step
    and the final :data:`OSC_WINDOW` steps (see :func:`simulation._check_memory`).
    """
    from .exceptions import InputError
    from .simulation import _check_memory

    for run in PAPER_RUNS:
        f = get_formation(run.formation) if isinstance(run.formation, str) else run.formation
        try:
            _check_memory(n_trials, 2, run.n_steps, min(OSC_WINDOW, run.n_steps), f.n_robots, f.dim)
        except InputError as exc:
            raise InputError(f"--trials {n_trials}: run {run.key!r}: {exc}") from None


def reproduce_paper(output_dir, *, n_trials: int = 100, progress: bool = False) -> Path:
    """Reproduce section III into ``output_dir``: figures, runs and ``report.md``.

    Returns the path of ``report.md``. The files are written into a staging directory
    and moved into ``output_dir`` once every one is complete
    (:func:`newtonform._atomic.staged_directory`): a failure part way leaves
    ``output_dir`` as it was.
    """
    check_paper_memory(n_trials)
    outcomes: dict[str, RunOutcome] = {}
    for run in PAPER_RUNS:
        seed = outcomes[run.select_by].shown_seed if run.select_by in outcomes else None
        outcomes[run.key] = run_paper_scenario(run, n_trials=n_trials, shown_seed=seed, progress=progress)
    with staged_directory(output_dir) as stage:
        _write_paper_files(stage.root, outcomes, n_trials, progress=progress)
    return Path(output_dir) / "report.md"


def _write_paper_files(out: Path, outcomes: dict[str, RunOutcome], n_trials: int, *, progress: bool) -> None:
    """The figures, runs and ``report.md`` of :func:`reproduce_paper`, written into ``out``."""
    from .plotting.trajectory import save_run_figures

    (out / "figures").mkdir(parents=True, exist_ok=True)

    figures: dict[str, list[tuple[str, int | None, str]]] = {}
    for key, oc in outcomes.items():
        rdir = out / "runs" / key
        rdir.mkdir(parents=True, exist_ok=True)
        write_trajectory_csv(oc.shown.steps, oc.shown.positions, rdir / "trajectory.csv")
        write_json({**oc.shown.summary(), "step_size": STEP_SIZE}, rdir / "summary.json")
        names = {
            kind: f"{f'fig{num}_' if num else ''}{key}_{kind}.png" for kind, num in oc.run.figures.items()
        }
        oc.shown.save(rdir / "trajectory.npz")
        save_run_figures(oc.shown, out / "figures", names)
        figures[key] = [(kind, oc.run.figures[kind], name) for kind, name in names.items()]
    extras = _paper_extras(out / "figures", outcomes, progress=progress)
    text = _report_text(outcomes, figures, n_trials) + "\n".join(extras)
    (out / "report.md").write_text(text, encoding="utf-8")


def _paper_extras(fig_dir: Path, outcomes: dict[str, RunOutcome], *, progress: bool) -> list[str]:
    """Figs 1-2, the navigation example (eq. 9-10) and the runs' GIFs; returns the report's lines."""
    from .animation import save_animation
    from .animation.navigation import save_navigation_animation
    from .navigation import navigate
    from .plotting.navigation import plot_navigation
    from .plotting.paper import moving_targets_figure, plot_formation_shape
    from .plotting.trajectory import new_axes, save_figure

    tri = get_formation("paper-triangle")
    ax = new_axes()
    plot_formation_shape(tri, ax=ax)
    save_figure(ax, fig_dir / "fig1_paper-triangle_shape.png")
    shown = outcomes["triangle-fixed"].shown
    moving_targets_figure(shown.positions[0], tri, step=int(shown.steps[0])).savefig(
        fig_dir / "fig2_paper-triangle_moving_targets.png", dpi=120
    )
    nav = navigate(np.array(NAVIGATION_TARGETS), np.array(NAVIGATION_START))
    ax = new_axes()
    plot_navigation(nav, ax=ax)
    save_figure(ax, fig_dir / "navigation_eq9-10.png")
    save_navigation_animation(nav, fig_dir / "navigation_eq9-10.gif")
    gifs = []
    for key, oc in outcomes.items():
        name = f"{key}_animation.gif"
        save_animation(
            oc.shown, fig_dir / name, max_frames=ANIMATION_FRAMES, dpi=ANIMATION_DPI, progress=progress
        )
        gifs.append((key, oc, name))
    start = ", ".join(f"{v:g}" for v in NAVIGATION_START)
    lines = [
        "",
        "## The paper's explanatory figures and the navigation example",
        "",
        "Fig. 1: the equilateral triangle of side 6 and its six robots (vertices 0-2, edge "
        "midpoints 3-5); the solid edges are the shortest desired distances.",
        "",
        "![fig. 1: the triangle's shape](figures/fig1_paper-triangle_shape.png)",
        "",
        f"Fig. 2: each robot's moving targets at step {int(shown.steps[0])} of the shown triangle run "
        f"(seed {outcomes['triangle-fixed'].shown_seed}): for robot i and each other robot j the star "
        "is Z_ij = X_j + d_ij (X_i - X_j)/||X_i - X_j||, the point at the desired distance from j on the "
        "line joining them.",
        "",
        "![fig. 2: moving targets](figures/fig2_paper-triangle_moving_targets.png)",
        "",
        f"Navigation (eq. 9-10): full Newton steps from ({start}) on the target function of the "
        f"targets {', '.join(str(t) for t in NAVIGATION_TARGETS)} (eq. 8): {nav.message}. The "
        "animation adds one iterate per frame.",
        "",
        "![navigation, eq. 9-10](figures/navigation_eq9-10.png)",
        "",
        "![navigation animation](figures/navigation_eq9-10.gif)",
        "",
        "## Animations of the shown runs",
        "",
        f"Each GIF is thinned to at most {ANIMATION_FRAMES} evenly spaced steps (first and last kept); "
        "edges are coloured by their error |‖X_i − X_j‖ − d_ij| on a log scale with the tolerance "
        "marked. Make others with `newtonform animate runs/KEY --output FILE.gif|.mp4|.html`.",
        "",
    ]
    for key, oc, name in gifs:
        lines += [f"### {key} (seed {oc.shown_seed})", "", f"![{key} animation](figures/{name})", ""]
    return lines


def _fmt_steps(steps: np.ndarray) -> str:
    if len(steps) == 0:
        return "none converged"
    q1, med, q3 = np.percentile(steps, [25, 50, 75])
    return f"median {med:.0f} (IQR {q1:.0f}-{q3:.0f})"


def _report_text(outcomes: dict[str, RunOutcome], figures, n_trials: int) -> str:
    tf, ta, pa = outcomes["triangle-fixed"], outcomes["triangle-adaptive"], outcomes["parallelogram-adaptive"]
    tol = DEFAULT_TOLERANCE

    def osc_all(oc):
        o = oc.metrics["oscillation"][oc.metrics["converged"]]
        return f"median {np.median(o):.3g}" if len(o) else "none converged"

    def shown_osc(oc):
        return trajectory_metrics(oc.shown, window=OSC_WINDOW)["oscillation"]

    def conv(oc):
        k = oc.shown.convergence_step
        return "did not converge" if k is None else f"{k} steps"

    lines = [
        "# Reproduction of the paper's simulations (section III)",
        "",
        f"newtonform {__version__}. N = 6 robots, lambda = {STEP_SIZE}, complete graph, error "
        "weighting (eq. 19), synchronous updates. Start `s` is uniform in [0, 10]^2 from "
        "`numpy.random.default_rng(s)`; "
        f"{n_trials} starts (s = 0..{n_trials - 1}) per run. The shown run is the first start, in "
        "seed order, on which the fixed-step triangle (for both triangle runs) or the "
        f"parallelogram converges: seed {tf.shown_seed} for the triangle, seed {pa.shown_seed} "
        "for the parallelogram. Replay one with "
        "`newtonform simulate --formation paper-triangle --seed S --steps 1400`.",
        "",
        f"Converged means the largest pair error max_ij |‖X_i − X_j‖ − d_ij| (eq. 18) stays below "
        f"{tol} from some step to the end of the run; the convergence step is the first such "
        f"step. Oscillation is the largest half peak-to-peak swing of a pair distance over the "
        f"last {OSC_WINDOW} steps.",
        "",
        "## The paper's claims beside the measurements",
        "",
        "| paper claim | shown run | over all starts |",
        "|---|---|---|",
        f"| Triangle, fixed step: forms in about 400 steps (fig. 5) | {conv(tf)} (seed "
        f"{tf.shown_seed}) | {tf.converged_steps().size}/{n_trials} converge; "
        f"{_fmt_steps(tf.converged_steps())} |",
        f"| Fixed step: distances oscillate around the targets, amplitude near lambda = "
        f"{STEP_SIZE} (fig. 6) | oscillation {shown_osc(tf):.3g} | {osc_all(tf)} over converged |",
        f"| Adaptive step: no oscillation (fig. 8) | oscillation {shown_osc(ta):.3g}, "
        f"{conv(ta)} | {ta.converged_steps().size}/{n_trials} converge; {osc_all(ta)}; "
        f"{_fmt_steps(ta.converged_steps())} |",
        f"| Parallelogram, adaptive: forms in about 1800 steps (fig. 11) | {conv(pa)} (seed "
        f"{pa.shown_seed}) | {pa.converged_steps().size}/{n_trials} converge; "
        f"{_fmt_steps(pa.converged_steps())} |",
        "",
        "## Success over the seeded starts",
        "",
        "| run | steps | converged | success fraction | convergence steps | median final max error |",
        "|---|---|---|---|---|---|",
    ]
    for oc in outcomes.values():
        m = oc.metrics
        lines.append(
            f"| {oc.run.key} | {oc.run.n_steps} | {int(m['converged'].sum())}/{n_trials} | "
            f"{oc.success_fraction:.2f} | {_fmt_steps(oc.converged_steps())} | "
            f"{np.median(m['final_max_error']):.3g} |"
        )
    lines += [
        "",
        "The paper shows one run per case and says convergence is only local (section II). To "
        "tell slow starts from wrong final configurations, every start that had not converged "
        f"was run on for {EXTEND_FACTOR} times as many steps again, from where it stopped:",
        "",
        "| run | not converged | converged later | still not converged | their median final max error |",
        "|---|---|---|---|---|",
    ]
    for oc in outcomes.values():
        n_fail = int((~oc.metrics["converged"]).sum())
        still = oc.still_failed_errors
        med = f"{np.median(still):.3g}" if still is not None and len(still) else "-"
        lines.append(
            f"| {oc.run.key} | {n_fail} | {oc.n_late} (within {(1 + EXTEND_FACTOR) * oc.run.n_steps} "
            f"steps in all) | {n_fail - oc.n_late} | {med} |"
        )
    lines += [
        "",
        "The starts still unconverged after that stay in a wrong configuration: their max pair "
        "error is of the order of the desired distances, not of lambda. `newtonform sweep` "
        "measures this over thousands of starts and beside other formation laws.",
        "",
        "## Figures",
        "",
    ]
    for key, figs in figures.items():
        lines.append(f"### {key}")
        lines.append("")
        for kind, num, name in figs:
            cap = f"like the paper's fig. {num}" if num else "not in the paper"
            lines.append(f"![{key} {kind} ({cap})](figures/{name})")
            lines.append("")
    return "\n".join(lines)
