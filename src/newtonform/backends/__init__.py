"""Backends: other simulators whose robots follow newtonform's waypoints.

Each backend is an optional extra, imported only when it is used:

- :mod:`newtonform.backends.irsim`: IR-SIM (``pip install newtonform[irsim]``).
- :mod:`newtonform.backends.mujoco`: MuJoCo bodies with contacts (``pip install newtonform[mujoco]``).

They drive the robots through the streaming API (:mod:`newtonform.stream`).
"""

__all__: list[str] = []
