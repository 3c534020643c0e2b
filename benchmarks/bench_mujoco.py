"""Cost per law step of the MuJoCo backend: physics substeps plus the law, at 6 and 100 robots.

One law (control) step of :func:`newtonform.backends.mujoco.run_mujoco` is one call of the
controller (the ``newton-pairwise`` law with the adaptive step rule, on one numba thread)
and ``control_period / timestep`` = 10 physics steps (``mujoco.mj_step``, contacts on, with
the contact counting of :meth:`MujocoScene.step`). Cases:

* ``paper-triangle``: 6 robots, random starts in ``[0, 10]^2`` (seed 0), radius 0.25;
* ``grid-10x10``: 100 robots, a 10 x 10 grid of spacing 2 as the formation, random starts
  in ``[0, 30]^2`` (seed 0), radius 0.25.

For each base (holonomic, unicycle) the table gives the wall time per law step of the
control loop (``MujocoTrajectory.loop_seconds``: building the model and the final metrics
excluded), its share spent in physics (the commands, ``mj_step`` and the per-step contact
counting) and in the law (the rest is the driver's own NumPy between them), the
physics time per physics step, and for comparison the time per step of ``nf.simulate``
(one trial of point robots, the compiled engine, ``10 --steps`` steps) from the same start.
Timings are the best of ``--repeat`` runs of ``--steps`` law steps. The machine may be
shared: compare ratios within one run.

``--starts K``: instead, the outcomes of the paper triangle (radius 0.25, adaptive step,
1400 law steps) from the random starts of seeds ``0..K-1``: how many formed (max pair
error of the driven points below the tolerance at the end), how many had robot-robot
contacts, and how many of those formed; for ``nf.simulate`` (point robots, no contacts),
holonomic MuJoCo robots, and unicycles with the look-ahead ``l = r`` and ``l = 2 r``.

``--render``: instead, the time of one 640 x 480 offscreen frame
(:func:`newtonform.backends.mujoco_render.render_frames`, best of ``--repeat`` passes of 10
frames of a 100-step triangle run).

``--threads``: instead, the median and best time of one ``newton-pairwise`` law step of
the 6-robot triangle (one trial, as the MuJoCo loop calls it) on numba's default number of
threads and on one thread (200 calls each), the reason the loop runs the law on one thread.

Usage::

    python benchmarks/bench_mujoco.py
    python benchmarks/bench_mujoco.py --steps 100 --repeat 5
    python benchmarks/bench_mujoco.py --starts 20
    python benchmarks/bench_mujoco.py --render
    python benchmarks/bench_mujoco.py --threads
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import newtonform as nf
from newtonform.backends.mujoco import run_mujoco
from newtonform.shapes import grid

R = 0.25
#: Physics steps per law step (the defaults: control period 0.1 s, time step 0.01 s).
SUBSTEPS = 10


def cases():
    tri = nf.get_formation("paper-triangle")
    big = grid(10, 10, spacing=2.0)
    return [
        ("paper-triangle", tri, nf.random_initial_positions(tri, rng=0, robot_radius=R)),
        ("grid-10x10", big, nf.random_initial_positions(big, rng=0, box=(0.0, 30.0), robot_radius=R)),
    ]


def law_step_cost(f, x0, base, steps, repeat):
    """Best (loop, physics, law) seconds per law step over ``repeat`` runs (the control loop only)."""
    run_mujoco(f, x0, n_steps=2, base=base, step_rule="adaptive", robot_radius=R)  # compile the law
    best = None
    for _ in range(repeat):
        tr = run_mujoco(f, x0, n_steps=steps, base=base, step_rule="adaptive", robot_radius=R)
        total = tr.loop_seconds
        row = (total / steps, tr.physics_seconds / steps, tr.law_seconds / steps)
        best = row if best is None or row[0] < best[0] else best
    return best


def simulate_cost(f, x0, steps, repeat):
    """Best seconds per step of ``nf.simulate`` (one trial, single integrators) on the same start."""
    nf.simulate(f, x0, n_steps=2, step_rule="adaptive")
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        nf.simulate(f, x0, n_steps=steps, step_rule="adaptive")
        best = min(best, (time.perf_counter() - t) / steps)
    return best


def starts(k):
    """Outcome counts of the paper triangle from seeds ``0..k-1`` (module docstring)."""
    f = nf.get_formation("paper-triangle")
    x0s = [nf.random_initial_positions(f, rng=s, robot_radius=R) for s in range(k)]
    print(f"{'model':<26} {'formed':>7} {'contacts':>9} {'formed with contacts':>21}")
    ref = [nf.simulate(f, x0, n_steps=1400, step_rule="adaptive") for x0 in x0s]
    formed = sum(t.final_max_error < t.tolerance for t in ref)
    print(f"{'simulate (point robots)':<26} {formed:>4}/{k} {'-':>9} {'-':>21}")
    for label, kw in [
        ("holonomic", {}),
        ("unicycle, l = r", {"base": "unicycle", "look_ahead": R}),
        ("unicycle, l = 2 r", {"base": "unicycle", "look_ahead": 2 * R}),
    ]:
        runs = [run_mujoco(f, x0, n_steps=1400, step_rule="adaptive", robot_radius=R, **kw) for x0 in x0s]
        ok = np.array([t.control_max_error[-1] < t.tolerance for t in runs])
        hit = np.array([t.n_robot_contacts > 0 for t in runs])
        print(f"{label:<26} {ok.sum():>4}/{k} {hit.sum():>6}/{k} {(ok & hit).sum():>18}/{hit.sum()}")


def render(repeat):
    """Best seconds per 640 x 480 frame (module docstring)."""
    from newtonform.backends.mujoco_render import offscreen_available, render_frames

    ok, why = offscreen_available()
    if not ok:
        print(why)
        return
    f = nf.get_formation("paper-triangle")
    tr = run_mujoco(f, nf.random_initial_positions(f, rng=0, robot_radius=R), n_steps=100)
    render_frames(tr, width=640, height=480, max_frames=2)
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        render_frames(tr, width=640, height=480, max_frames=10)
        best = min(best, (time.perf_counter() - t) / 10)
    print(f"one 640 x 480 frame ({why}): {best * 1e3:.0f} ms")


def threads():
    """Median and best seconds of one 6-robot law step on the default and on one numba thread."""
    import numba

    from newtonform.pipeline import build_pipeline

    f = nf.get_formation("paper-triangle")
    law = build_pipeline(f).law
    x = nf.random_initial_positions(f, rng=0)[None]
    lam = np.full((1, f.n_robots), 0.01)
    law.step(x, lam)
    default = numba.get_num_threads()
    for n in (default, 1):
        numba.set_num_threads(n)
        times = []
        for _ in range(200):
            t = time.perf_counter()
            law.step(x, lam)
            times.append(time.perf_counter() - t)
        print(f"{n} numba thread(s): median {np.median(times) * 1e6:.0f} us, best {min(times) * 1e6:.0f} us")
    numba.set_num_threads(default)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200, help="law steps per timed run")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs; the best is reported")
    ap.add_argument("--starts", type=int, default=0, help="outcomes of the triangle from this many starts")
    ap.add_argument("--render", action="store_true", help="time offscreen frames instead")
    ap.add_argument("--threads", action="store_true", help="time the law on default vs one numba thread")
    args = ap.parse_args(argv)
    if args.starts:
        return starts(args.starts)
    if args.render:
        return render(args.repeat)
    if args.threads:
        return threads()
    print(
        f"{'case':<15} {'N':>4} {'base':<9} {'per law step':>13} {'physics':>8} {'law':>6} "
        f"{'per physics step':>17} {'simulate per step':>18}"
    )
    for name, f, x0 in cases():
        si = simulate_cost(f, x0, 10 * args.steps, args.repeat)
        for base in ("holonomic", "unicycle"):
            total, phys, law = law_step_cost(f, x0, base, args.steps, args.repeat)
            print(
                f"{name:<15} {f.n_robots:>4} {base:<9} {total * 1e3:>10.3f} ms {phys / total:>7.0%} "
                f"{law / total:>6.0%} {phys / SUBSTEPS * 1e6:>14.1f} us {si * 1e6:>15.1f} us"
            )


if __name__ == "__main__":
    main()
