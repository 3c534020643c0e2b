"""
The paper's triangle: fixed and adaptive step size
==================================================

Six robots form the paper's equilateral triangle (side 6: the three vertices and
the three edge midpoints) with the pairwise Newton method and error weighting
(eq. 19), from one random start in ``[0, 10]^2``. With the fixed step
``lambda = 0.01`` the robots keep moving ``lambda`` per step and oscillate around
their targets (the paper's figs. 5-6); the adaptive rule halves ``lambda_i`` once
every pair error of robot ``i`` is below ``2 lambda_i`` and the oscillation goes
away (figs. 7-8). See docs/paper-reading.md, sections 3 and 4.
"""

import matplotlib.pyplot as plt

import newtonform as nf

f = nf.get_formation("paper-triangle")
x0 = nf.random_initial_positions(f, rng=0)  # (n_robots, dim) = (6, 2)

runs = {
    rule: nf.simulate(f, x0, n_steps=1400, step_size=0.01, step_rule=rule, weighting="error")
    for rule in ("fixed", "adaptive")
}
for rule, traj in runs.items():
    print(f"{rule:>8}: {traj.message}")

# %%
# The paths and the final positions of the adaptive run:
fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
runs["adaptive"].plot("paths", ax=axes[0])
runs["adaptive"].plot("final", ax=axes[1])
fig.tight_layout()

# %%
# The last 100 steps of every robot-pair distance: the fixed step oscillates around
# the desired distances 3, 6 and 3 sqrt(3); the adaptive step settles.
fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
for ax, (rule, traj) in zip(axes, runs.items(), strict=True):
    traj.plot("distances", ax=ax, steps=slice(traj.n_steps - 100, None))
    ax.set_title(f"{rule} step")
fig.tight_layout()
