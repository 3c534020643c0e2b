"""Backends: other simulators that the formation laws drive through newtonform's pipeline.

Each backend lives in its own module and imports its simulator only when it runs, so
that this package imports nothing heavy (``newtonform.backends.mujoco``: MuJoCo).
"""

__all__: list[str] = []
