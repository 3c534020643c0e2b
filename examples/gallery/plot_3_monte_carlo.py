"""
How often does each law succeed? A small Monte Carlo run
========================================================

The paper shows one run per shape. :func:`newtonform.simulate_batch` runs many
random starts at once (batches add a leading ``n_trials`` axis); here 40 starts of
the paper's parallelogram for three laws, with the paper's adaptive step. The
success rate comes with a Wilson 95 % interval. For large grids with resumable,
parallel runs use ``newtonform sweep`` (docs/sweep.md).
"""

import matplotlib.pyplot as plt
import numpy as np

import newtonform as nf
from newtonform.stats import wilson_interval

f = nf.get_formation("paper-parallelogram")
rng = np.random.default_rng(1)
x0 = np.stack([nf.random_initial_positions(f, rng=rng) for _ in range(40)])  # (40, 6, 2)

methods = ["newton-pairwise", "gradient-squared", "gradient-distance"]
rates, lows, highs = [], [], []
for method in methods:
    batch = nf.simulate_batch(f, x0, n_steps=2500, method=method, step_rule="adaptive", record_every=None)
    k = int(batch.converged.sum())
    low, high = wilson_interval(k, batch.n_trials)
    rates.append(k / batch.n_trials)
    lows.append(low)
    highs.append(high)
    steps = batch.convergence_step[batch.converged]
    median = f"{np.median(steps):.0f}" if k else "-"
    print(f"{method:>18}: {k}/{batch.n_trials} converged, median convergence step {median}")

fig, ax = plt.subplots(figsize=(6, 3.5))
y = np.arange(len(methods))
rates = np.array(rates)
ax.errorbar(rates, y, xerr=[rates - np.array(lows), np.array(highs) - rates], fmt="o", capsize=4)
ax.set_yticks(y, methods)
ax.set_xlim(0, 1)
ax.set_xlabel("success rate (Wilson 95 % interval)")
ax.set_title("paper-parallelogram, 40 random starts")
fig.tight_layout()
