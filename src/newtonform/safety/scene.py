"""What every safety stage knows of the scene: the robots' size, the obstacles, the reference path.

The safety stage sits between the law and the vehicles, and so does everything that
concerns the robots' bodies and their surroundings. Every safety filter (``none``
included) declares these options, so they reach the API, the command line
(``--robot-radius``, ``--world``, ``--path``, ``--formation-speed``,
``--tracking-gain``), sweep axes and results columns whatever the filter:

``robot_radius``
    The robots' radius; default the formation's (``Formation.robot_radius``, the
    formation file's ``robot_radius`` key). Results count collisions against it
    (:mod:`newtonform.metrics`); ``cbf`` keeps every pair ``2 robot_radius`` apart.
``world``
    A world file of convex obstacles (:class:`newtonform.world.World`, or a World
    object through the API). Random starts are drawn outside them, given starts that
    overlap one are refused, results count robot-obstacle contacts.
``path``, ``formation_speed``, ``tracking_gain``
    A reference path for the formation's centre (:mod:`newtonform.reference`: a
    waypoint file, or a ReferencePath / callable through the API) followed at
    ``formation_speed`` per step with the tracking rule of that module.
"""

from __future__ import annotations

from typing import ClassVar

from ..exceptions import InputError
from ..options import Option, Stage

__all__ = ["SCENE_OPTIONS", "SceneStage"]

#: The options every safety stage declares (module docstring).
SCENE_OPTIONS = (
    Option(
        "robot_radius",
        float,
        None,
        "robot radius: pairs closer than twice it collide (default: the formation file's robot_radius, or 0)",
        low=0.0,
    ),
    Option(
        "world", str, None, "world file of convex obstacles (YAML; docs/safety.md; default: no obstacles)"
    ),
    Option(
        "path",
        str,
        None,
        "reference path of the formation's centre (YAML waypoints; docs/safety.md; default: no path, "
        "the formation forms where it starts)",
    ),
    Option(
        "formation_speed",
        float,
        0.0,
        "distance per step the path's reference point moves (keep it below the step size)",
        low=0.0,
    ),
    Option(
        "tracking_gain",
        float,
        0.1,
        "gain of the pull of the formation's centroid towards the path's reference point",
        low=0.0,
    ),
)


class SceneStage(Stage):
    """Base of the safety stages: the scene options of the module docstring.

    ``world`` may also be a :class:`~newtonform.world.World` and ``path`` a
    :class:`~newtonform.reference.ReferencePath` or a callable ``k -> point``
    (the results then record a label: ``World(sha256=...)``, the path's name).
    """

    kind: ClassVar[str] = "safety"
    options: ClassVar[tuple] = SCENE_OPTIONS

    def __init__(self, **values):
        from ..reference import ReferencePath
        from ..world import World

        self._world = None
        self._path = None
        world = values.get("world")
        if isinstance(world, World):
            self._world = world
            values["world"] = f"World(sha256={world.fingerprint()[:16]})"
        path = values.get("path")
        if isinstance(path, ReferencePath):
            self._path = path
            values["path"] = path.name
        elif callable(path):
            raise InputError(
                "a callable path needs its dimension: pass ReferencePath.from_callable(func, dim) as path"
            )
        super().__init__(**values)

    @property
    def world(self):
        """The :class:`~newtonform.world.World` of the ``world`` option, or None (read when first used)."""
        if self._world is None and self.values["world"] is not None:
            from ..world import World

            self._world = World.from_file(self.values["world"])
        return self._world

    @property
    def path(self):
        """The :class:`~newtonform.reference.ReferencePath` of the ``path`` option, or None."""
        if self._path is None and self.values["path"] is not None:
            from ..reference import ReferencePath

            self._path = ReferencePath.from_file(self.values["path"])
        return self._path

    @property
    def scene_is_neutral(self) -> bool:
        """No radius, obstacles or path were given (the paper's point robots in free space)."""
        return all(self.values[o.name] == o.default for o in SCENE_OPTIONS)

    def robot_radius(self, formation) -> float:
        """The radius in force: the option, else the formation's."""
        r = self.values["robot_radius"]
        return float(formation.robot_radius if r is None else r)
