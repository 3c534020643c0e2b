"""
Five laws from one start
========================

Every registered law runs from the same random start of the paper's triangle, with
the same top speed (each robot moves at most ``lambda = 0.01`` per step). The plot
shows the max pair error ``max_ij xi_ij`` (eq. 18) over the steps; the table what
each run reached. A law that stalls above the tolerance has found a wrong
configuration: convergence is only local (docs/paper-reading.md section 4).
"""

import matplotlib.pyplot as plt
import numpy as np

import newtonform as nf

f = nf.get_formation("paper-triangle")
x0 = nf.random_initial_positions(f, rng=4)

fig, ax = plt.subplots(figsize=(7, 4))
for method in nf.LAWS.names():
    traj = nf.simulate(f, x0, n_steps=1500, method=method, step_rule="adaptive")
    ax.semilogy(np.maximum(traj.max_error, 1e-16), label=method)  # (n_steps + 1,)
    print(f"{method:>18}: {traj.message}")
ax.axhline(nf.DEFAULT_TOLERANCE, color="k", ls=":", lw=1, label="tolerance")
ax.set_xlabel("step k")
ax.set_ylabel("max pair error")
ax.legend(fontsize="small")
fig.tight_layout()
