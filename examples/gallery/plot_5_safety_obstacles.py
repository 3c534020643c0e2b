"""
Past obstacles with the safety filter
=====================================

The paper's triangle, with robots as discs of radius 0.4, follows a straight
reference path past two obstacles at ``formation_speed = 0.008`` per step. The
``cbf`` safety filter (a control barrier function, between the law and the
vehicles) keeps the robots apart and off the obstacles while the shape law and the
path's tracking term move the formation along (docs/safety.md). The world and the
path are built in Python here; ``examples/triangle_crossing.py`` runs the longer
crossing of ``examples/obstacle-field/`` from its YAML files.
"""

import matplotlib.pyplot as plt
import numpy as np

import newtonform as nf
from newtonform.reference import ReferencePath
from newtonform.world import Circle, World

world = World(2, (Circle(np.array([5.0, 1.2]), 0.8), Circle(np.array([8.0, -2.6]), 0.7)))
path = ReferencePath([[0.0, 0.0], [9.0, 0.0]])  # 1125 steps at 0.008, then the shape settles

f = nf.get_formation("paper-triangle")
x0 = f.template - f.template.mean(axis=0)  # in shape, centred on the path's start
for safety in ("none", "cbf"):
    traj = nf.simulate(
        f,
        x0,
        n_steps=1600,
        step_size=0.01,
        safety=safety,
        robot_radius=0.4,
        world=world,
        path=path,
        formation_speed=0.008,
        record_every=5,
    )
    print(
        f"{safety:>4}: robot-obstacle contacts {traj.n_obstacle_collisions}, "
        f"smallest clearance to an obstacle {traj.min_obstacle_clearance:.3f}, "
        f"filter active in {traj.n_filter_active} steps"
    )
    print(f"      at the end: {traj.message}")

# %%
# The run with the filter: paths, discs at the end, obstacles and the reference path.
fig, ax = plt.subplots(figsize=(9, 4.5))
traj.plot("paths", ax=ax, world=world, path=path)
fig.tight_layout()
