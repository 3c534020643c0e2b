"""
Waypoints for robots that lag behind
====================================

The paper's method generates waypoints; a low-level controller on each real vehicle
has to reach them (docs/paper-reading.md section 5). :class:`newtonform.stream.
FormationController` runs the step pipeline one step at a time on measured
positions, so the loop can be closed by robots or another simulator. Here the
"robots" are a stand-in: each covers only 60 % of the way to its waypoint per step,
and its position is measured with noise of standard deviation 0.002. From this start
the controller still forms the paper's triangle. The adaptive step halves
``lambda_i`` as the robots arrive, but only while the measured errors fall below
``2 lambda_i``: the noise stops the halving and leaves a small error floor.
"""

import matplotlib.pyplot as plt
import numpy as np

import newtonform as nf
from newtonform.stream import FormationController

f = nf.get_formation("paper-triangle")
rng = np.random.default_rng(0)
x = nf.random_initial_positions(f, rng=rng)  # the robots' true positions, (6, 2)

ctrl = FormationController(f, step_size=0.01, step_rule="adaptive")
errors, lam = [], []
for _ in range(1500):
    measured = x + rng.normal(scale=0.002, size=x.shape)
    waypoints = ctrl.step(measured)  # (n_robots, dim)
    x = x + 0.6 * (waypoints - x)  # the low-level controller gets 60 % of the way there
    errors.append(ctrl.max_error)
    lam.append(ctrl.step_sizes.max())
print(f"after {ctrl.k} steps: max pair error {ctrl.max_error:.4f}, converged {bool(ctrl.converged)}")

fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 4))
ax0.semilogy(errors)
ax0.axhline(ctrl.tolerance, color="k", ls=":", lw=1)
ax0.set_xlabel("step k")
ax0.set_ylabel("max pair error (measured)")
ax1.semilogy(lam)
ax1.set_xlabel("step k")
ax1.set_ylabel("largest step size lambda_i")
fig.tight_layout()
