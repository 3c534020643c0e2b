"""Export a formation experiment that the Robotarium accepts (``newtonform robotarium export``).

:func:`export_experiment` writes two files into a directory:

``main.py``
    The experiment, written against the Robotarium's Python simulator ``rps`` (2.1.0):
    it creates ``rps.robotarium.Robotarium``, runs the chosen law on the chosen points
    of the robots, filters it with one of ``rps``'s own barrier certificates, maps it to
    unicycle commands with one of ``rps``'s mappings, clips each wheel as the Robotarium
    does, and ends with ``r.debug()``.
``formation_law.py``
    A copy of :mod:`newtonform.robotarium.formation_law`: the law in plain NumPy.

Both import only the standard library, NumPy and ``rps``: the Robotarium runs only the
libraries of its ``libraries.txt`` (NumPy, SciPy, CVXOPT, ...; not numba, not newtonform).
Everything is at the Robotarium's units (metres, seconds, m/s) and limits
(:mod:`newtonform.robotarium.constants`): the formation is scaled so that its largest
distance between two robots is ``size`` metres, which fits the 3.2 m x 2.0 m arena in
any orientation; the law moves at most ``speed * TIME_STEP`` metres per iteration.
``docs/robotarium.md`` says how to run and submit it.
"""

from __future__ import annotations

import inspect
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._validation import check_choice, check_float, check_int
from .._version import __version__
from ..exceptions import InputError
from ..formation import Formation
from ..laws import make_law
from ..shapes import get_formation
from . import constants as C
from . import formation_law
from ._main_template import BARRIERS_CODE, MAIN_TEMPLATE, MAPPINGS_CODE

__all__ = [
    "BARRIERS",
    "MAPPINGS",
    "LAWS",
    "MAX_SIZE",
    "EXPERIMENT_FILES",
    "RobotariumExperiment",
    "export_experiment",
    "scale_to_arena",
]

#: The barrier certificates of ``rps`` an experiment can use (``none``: no filter).
BARRIERS = tuple(BARRIERS_CODE)
#: The single-integrator-to-unicycle maps of ``rps``: ``projection``
#: (``create_si_to_uni_mapping``: the law moves points ``PROJECTION_DISTANCE`` ahead of the
#: robots, exact single integrators) or ``dynamics`` (``create_si_to_uni_dynamics``: the law
#: moves the centres, the robots turn towards the velocity).
MAPPINGS = tuple(MAPPINGS_CODE)
#: The laws an experiment can run (written out in :mod:`newtonform.robotarium.formation_law`).
LAWS = tuple(formation_law.LAWS)
#: Metres: the largest ``size`` (:data:`newtonform.robotarium.constants.MAX_FORMATION_SIZE`).
MAX_SIZE = C.MAX_FORMATION_SIZE
#: The files an experiment consists of, the main script first.
EXPERIMENT_FILES = ("main.py", "formation_law.py")

#: ``rps``'s default projection distance (m).
_PROJECTION_DISTANCE = 0.05
#: ``rps``'s default barrier gain (of the cubic class-K function).
_BARRIER_GAIN = 100.0
#: Metres of margin beyond the Robotarium's own collision check in the safety radius.
_SAFETY_MARGIN = 0.03
#: Where the initial positions are drawn: ``|x| <= 1.2``, ``|y| <= 0.7`` (m).
_START_BOX = (1.2, 0.7)


@dataclass(frozen=True)
class RobotariumExperiment:
    """An exported experiment: where its files are and what it runs.

    Attributes
    ----------
    output_dir : Path
    files : tuple of Path
        ``main.py`` first, then ``formation_law.py``.
    formation : Formation
        The formation at the arena's scale (metres).
    scale : float
        Metres per unit of the original formation.
    law, barrier, mapping : str
    law_gain : float
        The law's gain (``robust_gain`` of newton-robust, ``gain`` of the gradient laws).
    step_size : float
        Metres per iteration: ``speed * TIME_STEP``.
    safety_radius : float
        Metres between the law's points that the barrier keeps.
    initial_conditions : ndarray, shape (3, n_robots)
        The initial poses ``[x; y; theta]`` the script asks the Robotarium for.
    settings : dict
        Every value written into ``main.py``.
    """

    output_dir: Path
    files: tuple
    formation: Formation
    scale: float
    law: str
    barrier: str
    mapping: str
    law_gain: float
    step_size: float
    safety_radius: float
    initial_conditions: np.ndarray
    settings: dict = field(default_factory=dict)

    @property
    def main_script(self) -> Path:
        return self.files[0]


def scale_to_arena(formation: Formation, size: float) -> tuple[Formation, float]:
    """The formation scaled so that its two farthest robots are ``size`` metres apart.

    Returns the scaled formation (same graph and robot order, name kept) and the scale
    (metres per unit). 2-D formations only.
    """
    where = "scale_to_arena"
    size = check_float(size, "size", where, low=0.0, low_open=True)
    if formation.dim != 2:
        raise InputError(f"the Robotarium is planar: formation {formation.name!r} is {formation.dim}-D")
    c = np.asarray(formation.template, dtype=float)
    diameter = float(np.sqrt(((c[:, None] - c[None]) ** 2).sum(axis=-1)).max())
    scale = size / diameter
    scaled = Formation.from_points(c * scale, name=formation.name, edges=_edges_or_none(formation))
    return scaled, scale


def _edges_or_none(formation: Formation):
    return None if formation.is_complete else formation.edges


def _literal(a: np.ndarray) -> str:
    """A Python literal of a 1-D or 2-D array, floats written exactly (``repr``), one row a line."""
    a = np.asarray(a)
    if a.ndim == 1:
        return repr(a.tolist())
    rows = ",\n    ".join(repr(row) for row in a.tolist())
    return f"[\n    {rows},\n]"


def _initial_conditions(n: int, spacing: float, rng) -> np.ndarray:
    """``(3, n)`` poses: positions uniform in the start box, ``spacing`` apart, headings uniform."""
    hx, hy = _START_BOX
    points: list[np.ndarray] = []
    for _ in range(20000):
        p = rng.uniform([-hx, -hy], [hx, hy])
        if all(np.hypot(*(p - q)) >= spacing for q in points):
            points.append(p)
            if len(points) == n:
                heading = rng.uniform(-math.pi, math.pi, n)
                return np.vstack([np.array(points).T, heading])
    raise InputError(
        f"cannot place {n} robots {spacing:.3f} m apart in the arena's middle "
        f"({2 * hx} m x {2 * hy} m): use fewer robots"
    )


def _indent(code: str) -> str:
    return code.replace("\n", "\n    ").replace("\n    \n", "\n\n")


def _write_files(out: Path, texts: dict[str, str], overwrite: bool) -> tuple:
    """Write every file, or none: each goes to a temporary file that is renamed at the end."""
    if not overwrite:
        present = [name for name in texts if (out / name).exists()]
        if present:
            raise InputError(
                f"output directory {str(out)!r} already holds {', '.join(present)}: "
                "choose another directory or overwrite"
            )
    out.mkdir(parents=True, exist_ok=True)
    temps = {}
    try:
        for name, text in texts.items():
            fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".tmp")
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
            temps[name] = Path(tmp)
        for name, tmp in temps.items():
            os.replace(tmp, out / name)
    finally:
        for tmp in temps.values():
            if tmp.exists():
                tmp.unlink()
    return tuple(out / name for name in texts)


def export_experiment(
    formation: Formation | str,
    output_dir: str | os.PathLike,
    *,
    law: str = "newton-robust",
    barrier: str = "si-with-boundary",
    mapping: str = "projection",
    size: float = 1.0,
    speed: float = 0.1,
    tolerance: float = 0.02,
    max_iterations: int = 3000,
    hold_iterations: int = 30,
    seed: int = 0,
    law_options: dict | None = None,
    overwrite: bool = False,
) -> RobotariumExperiment:
    """Write a Robotarium experiment (``main.py`` and ``formation_law.py``) into ``output_dir``.

    Parameters
    ----------
    formation : Formation or str
        A 2-D formation, or a built-in name; scaled to ``size`` (:func:`scale_to_arena`).
    output_dir : path
        Created if needed; existing experiment files are kept unless ``overwrite``.
    law : {"newton-robust", "gradient-squared", "gradient-distance"}
        The newtonform law, written out in NumPy (default gains as newtonform computes
        them for the scaled formation; ``law_options`` as in ``newtonform.laws.make_law``).
    barrier : {"si-with-boundary", "si", "uni-with-boundary", "none"}
        ``rps``'s barrier certificate: ``create_si_barrier_certificate_with_boundary``
        (robots and the arena's walls, the default), ``create_si_barrier_certificate``,
        ``create_uni_barrier_certificate_with_boundary`` (its own defaults), or none.
        The single-integrator ones act on the law's points with a safety radius that
        keeps the Robotarium's collision centres apart
        (``COLLISION_DIAMETER + 2 |projection distance - COLLISION_OFFSET|`` plus 0.03 m)
        and walls moved in by the projection distance.
    mapping : {"projection", "dynamics"}
        ``rps``'s map from the law's velocities to unicycle commands (:data:`MAPPINGS`).
    size : float, default 1.0
        Metres between the formation's two farthest robots, at most :data:`MAX_SIZE`.
    speed : float, default 0.1
        The law's top speed in m/s (below the Robotarium's 0.2 m/s); the law's step size
        is ``speed * TIME_STEP`` metres per iteration.
    tolerance : float, default 0.02
        Metres: the experiment ends once the max pair error of the law's points stays
        below it for ``hold_iterations`` iterations.
    max_iterations : int, default 3000
        The experiment ends after this many iterations in any case (about 99 s).
    hold_iterations : int, default 30
    seed : int, default 0
        Seeds the initial poses (drawn here and written into ``main.py``) and the
        script's own random generators.
    law_options : dict, optional
    overwrite : bool, default False

    Returns
    -------
    RobotariumExperiment

    Raises
    ------
    InputError
        An unknown choice, a value out of range, a formation that is not 2-D or too
        crowded at ``size`` for the safety radius, or existing files without ``overwrite``.
    """
    where = "export_experiment"
    law = check_choice(law, "law", where, LAWS)
    barrier = check_choice(barrier, "barrier", where, BARRIERS)
    mapping = check_choice(mapping, "mapping", where, MAPPINGS)
    size = check_float(size, "size", where, low=0.0, high=MAX_SIZE, low_open=True)
    speed = check_float(speed, "speed", where, low=0.0, high=C.MAX_LINEAR_VELOCITY, low_open=True)
    tolerance = check_float(tolerance, "tolerance", where, low=0.0, low_open=True)
    max_iterations = check_int(max_iterations, "max_iterations", where, low=1)
    hold_iterations = check_int(hold_iterations, "hold_iterations", where, low=1)
    seed = check_int(seed, "seed", where, low=0)
    f0 = get_formation(formation) if isinstance(formation, str) else formation
    if not isinstance(f0, Formation):
        raise InputError(
            f"{where}: formation must be a Formation or a built-in name; got {type(f0).__name__}"
        )
    f, scale = scale_to_arena(f0, size)
    n = f.n_robots
    if n < 2:
        raise InputError(f"{where}: a formation needs at least 2 robots; {f.name!r} has {n}")
    if n > 50:
        raise InputError(f"{where}: the Robotarium has at most 50 robots; {f.name!r} has {n}")

    ahead = _PROJECTION_DISTANCE if mapping == "projection" else 0.0
    radius = C.COLLISION_DIAMETER + 2 * abs(ahead - C.COLLISION_OFFSET) + _SAFETY_MARGIN
    c = np.asarray(f.template, dtype=float)
    gaps = np.sqrt(((c[:, None] - c[None]) ** 2).sum(axis=-1))
    closest = float(gaps[~np.eye(n, dtype=bool)].min())
    if closest < radius + 0.05:
        raise InputError(
            f"{where}: at size {size} m the formation's closest robots are {closest:.3f} m apart, "
            f"less than the safety radius {radius:.3f} m plus 0.05 m: give a larger size "
            f"(at most {MAX_SIZE} m) or a formation with fewer robots"
        )
    made = make_law(law, f, **dict(law_options or {}))
    gain = float(made.gain)
    rng = np.random.default_rng(seed)
    poses = _initial_conditions(n, max(0.4, radius + 0.1), rng)
    x0, x1, y0, y1 = C.BOUNDARIES
    walls = np.array([x0 + ahead, x1 - ahead, y0 + ahead, y1 - ahead])
    # The wheels' rim speeds of a point's velocity u under the projection map are at most
    # |u| sqrt(1 + (BASE_LENGTH / (2 d))^2); the barrier's limit keeps them below 0.2 m/s.
    rim = math.sqrt(1.0 + (C.BASE_LENGTH / (2 * _PROJECTION_DISTANCE)) ** 2)
    magnitude = max(speed, round(0.97 * C.MAX_LINEAR_VELOCITY / rim, 4))

    barrier_import, barrier_code = BARRIERS_CODE[barrier]
    mapping_import, mapping_code = MAPPINGS_CODE[mapping]
    imports = []
    if barrier_import:
        imports.append(f"from rps.utilities.barrier_certificates import {barrier_import}")
    imports.append(f"from rps.utilities.transformations import {mapping_import}")
    kind = formation_law.LAWS[law][1]
    settings = dict(
        formation_name=f.name,
        law=law,
        barrier=barrier,
        mapping=mapping,
        version=__version__,
        imports="\n".join(imports),
        law_function=formation_law.LAWS[law][0].__name__,
        law_array="TEMPLATE" if kind == "template" else "DISTANCES",
        n_robots=n,
        seed=seed,
        max_iterations=max_iterations,
        hold_iterations=hold_iterations,
        tolerance=tolerance,
        speed=speed,
        gain=gain,
        gain_meaning=(
            "robust_gain: each move is min(SPEED * TIME_STEP, LAW_GAIN * distance to the target)"
            if law == "newton-robust"
            else "per iteration: each move is LAW_GAIN * u_i, at most SPEED * TIME_STEP long"
        ),
        scale=scale,
        template=_literal(c),
        distances=_literal(np.asarray(f.distances, dtype=float)),
        adjacency=_literal(np.asarray(f.adjacency, dtype=bool)),
        initial_conditions=_literal(poses),
        projection_distance=_PROJECTION_DISTANCE,
        safety_radius=round(radius, 6),
        barrier_gain=_BARRIER_GAIN,
        magnitude_limit=magnitude,
        boundary_points=_literal(walls),
        wheel_margin=0.999,
        barrier_code_indented=_indent(barrier_code),
        mapping_code_indented=_indent(mapping_code),
        apply_si_barrier="        dxi = barrier(dxi, points)\n"
        if barrier in ("si", "si-with-boundary")
        else "",
        apply_uni_barrier="        dxu = barrier(dxu, x)\n" if barrier == "uni-with-boundary" else "",
    )
    main_text = MAIN_TEMPLATE.format(**settings)
    law_text = inspect.getsource(formation_law)
    files = _write_files(Path(output_dir), {"main.py": main_text, "formation_law.py": law_text}, overwrite)
    return RobotariumExperiment(
        output_dir=Path(output_dir),
        files=files,
        formation=f,
        scale=scale,
        law=law,
        barrier=barrier,
        mapping=mapping,
        law_gain=gain,
        step_size=speed * C.TIME_STEP,
        safety_radius=radius,
        initial_conditions=poses,
        settings={k: v for k, v in settings.items() if not k.endswith("_indented")},
    )
