"""
A formation in three dimensions
===============================

Erkmen's target function is defined in any dimension ``n``, and so is every law.
Six robots form a regular octahedron (unit edges) from a random start in
``[0, 3]^3``, with the pairwise Newton method and the adaptive step.
"""

import matplotlib.pyplot as plt

import newtonform as nf

f = nf.get_formation("octahedron")
print(f"{f.n_robots} robots in {f.dim}-D")
x0 = nf.random_initial_positions(f, rng=2, box=(0.0, 3.0))  # (6, 3)
traj = nf.simulate(f, x0, n_steps=1500, step_size=0.01, step_rule="adaptive")
print(traj.message)
print("positions:", traj.positions.shape)  # (n_steps + 1, n_robots, dim)

fig = plt.figure(figsize=(10, 4.5))
ax3d = fig.add_subplot(1, 2, 1, projection="3d")
traj.plot("paths", ax=ax3d)
ax = fig.add_subplot(1, 2, 2)
traj.plot("distances", ax=ax)
fig.tight_layout()
