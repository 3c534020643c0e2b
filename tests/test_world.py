"""Tests of newtonform.world: obstacles from YAML, signed distances, start checks, sampling."""

import dataclasses
import math

import numpy as np
import pytest

from newtonform import InputError
from newtonform.world import Box, Circle, Polygon, Sphere, World

WORLD_2D = """
dim: 2
obstacles:
  - {type: circle, center: [3, 4], radius: 1}
  - {type: polygon, vertices: [[0, 0], [4, 0], [0, 3]]}
  - {type: box, min: [0, 7], max: [2, 9]}
"""

WORLD_3D = """
dim: 3
obstacles:
  - {type: sphere, center: [1, 2, 3], radius: 2}
  - {type: box, min: [0, 0, 0], max: [1, 2, 3]}
"""


@pytest.fixture
def world2(tmp_path):
    path = tmp_path / "w2.yaml"
    path.write_text(WORLD_2D)
    return World.from_file(path)


@pytest.fixture
def world3(tmp_path):
    path = tmp_path / "w3.yaml"
    path.write_text(WORLD_3D)
    return World.from_file(path)


# ---------------------------------------------------------------------- hand-computed distances
def test_circle_distance_by_hand(world2):
    # |(0,0) - (3,4)| = 5, minus the radius 1; the normal points from the centre to the point.
    s, g = world2.signed_distance(np.array([[0.0, 0.0], [3.0, 4.5], [3.0, 4.0]]), return_normal=True)
    assert s[:, 0] == pytest.approx([4.0, -0.5, -1.0])
    np.testing.assert_allclose(g[:, 0], [[-0.6, -0.8], [0.0, 1.0], [1.0, 0.0]])  # e_1 at the centre


def test_polygon_distance_by_hand(world2):
    # The 3-4-5 right triangle. (1, 1) is its incentre, at the inradius (3 + 4 - 5) / 2 = 1 from
    # all three sides; (2, 2) is outside the hypotenuse 3x + 4y = 12 by (14 - 12) / 5 = 0.4;
    # (5, -1) is nearest to the vertex (4, 0), at sqrt(2).
    # (1, 0.5) is inside, 0.5 from the bottom side (1 and 1.4 from the others).
    pts = np.array([[1.0, 1.0], [2.0, 2.0], [5.0, -1.0], [2.0, 0.0], [1.0, 0.5]])
    s, g = world2.signed_distance(pts, return_normal=True)
    assert s[:, 1] == pytest.approx([-1.0, 0.4, math.sqrt(2), 0.0, -0.5])
    r = 1 / math.sqrt(2)
    np.testing.assert_allclose(g[1:, 1], [[0.6, 0.8], [r, -r], [0, -1], [0, -1]])


def test_box_distance_by_hand(world2, world3):
    s, g = world2.signed_distance(np.array([[3.0, 10.0], [1.0, 8.5], [1.0, 5.0]]), return_normal=True)
    assert s[:, 2] == pytest.approx([math.sqrt(2), -0.5, 2.0])
    np.testing.assert_allclose(g[:, 2], [[1 / math.sqrt(2), 1 / math.sqrt(2)], [0.0, 1.0], [0.0, -1.0]])
    s, g = world3.signed_distance(
        np.array([[2.0, 3.0, 4.0], [0.5, 1.0, 2.9], [-1.0, 1.0, 1.0]]), return_normal=True
    )
    assert s[:, 1] == pytest.approx([math.sqrt(3), -0.1, 1.0])
    np.testing.assert_allclose(g[:, 1, 2], [1 / math.sqrt(3), 1.0, 0.0])
    np.testing.assert_allclose(g[2, 1], [-1.0, 0.0, 0.0])


def test_sphere_distance_by_hand(world3):
    s, g = world3.signed_distance(
        np.array([[1.0, 2.0, 7.0], [1.0, 2.0, 3.0], [1.0, 0.5, 3.0]]), return_normal=True
    )
    assert s[:, 0] == pytest.approx([2.0, -2.0, -0.5])
    np.testing.assert_allclose(g[:, 0], [[0, 0, 1], [1, 0, 0], [0, -1, 0]])


def test_distance_shapes_and_normals_are_gradients(world2, rng):
    pts = rng.uniform(-2, 10, (3, 50, 2))
    s, g = world2.signed_distance(pts, return_normal=True)
    assert s.shape == (3, 50, 3) and g.shape == (3, 50, 3, 2)
    np.testing.assert_allclose(np.linalg.norm(g, axis=-1), 1.0)
    # Central differences of the distance equal the normal away from kinks.
    h = 1e-6
    for c in range(2):
        e = np.zeros(2)
        e[c] = h
        fd = (world2.signed_distance(pts + e) - world2.signed_distance(pts - e)) / (2 * h)
        smooth = np.abs(fd - g[..., c]) < 1e-4
        assert smooth.mean() > 0.97


def test_signed_distance_is_convex_along_segments(world2, world3, rng):
    # The safety filter relies on s(p + u) >= s(p) + g(p).u for every obstacle (convexity).
    for w in (world2, world3):
        p = rng.uniform(-2, 8, (2000, w.dim))
        u = rng.normal(size=p.shape)
        s0, g = w.signed_distance(p, return_normal=True)
        s1 = w.signed_distance(p + u)
        assert np.min(s1 - s0 - np.einsum("mkc,mc->mk", g, u)) >= -1e-12


def test_clockwise_polygon_is_reoriented():
    ccw = World.from_dict(
        {"dim": 2, "obstacles": [{"type": "polygon", "vertices": [[0, 0], [4, 0], [0, 3]]}]}
    )
    cw = World.from_dict({"dim": 2, "obstacles": [{"type": "polygon", "vertices": [[0, 0], [0, 3], [4, 0]]}]})
    pts = np.random.default_rng(1).uniform(-1, 5, (100, 2))
    np.testing.assert_allclose(cw.signed_distance(pts), ccw.signed_distance(pts))
    v = cw.obstacles[0].vertices
    assert np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]) > 0


def test_contains_and_clearance(world2):
    pts = np.array([[3.0, 4.0], [1.0, 1.0], [10.0, 10.0], [4.0, 4.0]])
    assert world2.contains(pts).tolist() == [True, True, False, True]  # (4, 4) is on the circle
    assert world2.clearance(pts)[2] == pytest.approx(math.hypot(8, 1))  # the box corner (2, 9)
    assert World(2).contains(pts).tolist() == [False] * 4
    assert np.all(np.isinf(World(2).clearance(pts)))


# ---------------------------------------------------------------------- construction
def test_world_is_frozen_and_read_only(world2):
    with pytest.raises(dataclasses.FrozenInstanceError):
        world2.dim = 3
    with pytest.raises(ValueError, match="read-only"):
        world2.obstacles[0].center[0] = 1.0
    for a in world2.kernel_arrays():
        assert not a.flags.writeable
    assert isinstance(world2.obstacles[0], Circle) and isinstance(world2.obstacles[1], Polygon)
    assert World.from_dict(world2.to_dict()).to_dict() == world2.to_dict()


def test_kernel_arrays_layout(world2, world3):
    balls, boxes, polys, counts = world2.kernel_arrays()
    assert balls.tolist() == [[3.0, 4.0, 1.0]]
    assert boxes.tolist() == [[[0.0, 7.0], [2.0, 9.0]]]
    assert polys.shape == (1, 3, 2) and counts.tolist() == [3]
    balls, boxes, polys, counts = world3.kernel_arrays()
    assert (
        balls.shape == (1, 4) and boxes.shape == (1, 2, 3) and polys.shape == (0, 1, 2) and counts.size == 0
    )


def test_numeric_strings_are_numbers():
    # YAML 1.1 reads 1e1 and 5e-1 (no dot) as strings.
    import yaml

    data = yaml.safe_load("dim: 2\nobstacles:\n  - {type: circle, center: [1e1, 0], radius: 5e-1}\n")
    assert data["obstacles"][0]["radius"] == "5e-1"
    w = World.from_dict(data)
    assert w.obstacles[0].radius == 0.5 and w.obstacles[0].center.tolist() == [10.0, 0.0]


@pytest.mark.parametrize(
    "obstacle,message",
    [
        (
            {"type": "circle", "center": [0, 0], "radius": True},
            r"obstacles\[0\].radius must be a number. Got bool True",
        ),
        (
            {"type": "circle", "center": [0, [1]], "radius": 1},
            r"obstacles\[0\].center\[1\] must be a number. Got list",
        ),
        (
            {"type": "circle", "center": [0, "abc"], "radius": 1},
            r"center\[1\] must be a number. Got the string 'abc'",
        ),
        ({"type": "circle", "center": [0, 0], "radius": "nan"}, r"radius must be a finite number"),
        ({"type": "circle", "center": [0, 0, 0], "radius": 1}, r"center must have 2 coordinates. Got 3"),
        ({"type": "circle", "center": [0, 0], "radius": -1}, r"radius must be positive. Got -1.0"),
        ({"type": "circle", "center": [0, 0], "radus": 1}, r"unknown key\(s\) 'radus' for a circle"),
        ({"type": "circle", "center": [0, 0]}, r"missing key 'radius' for a circle"),
        ({"type": "sphere", "center": [0, 0], "radius": 1}, r"a sphere is not allowed in a 2-D world"),
        ({"type": "disc"}, r"obstacles\[0\].type must be one of 'circle', 'sphere', 'polygon', 'box'"),
        ({"type": "box", "min": [0, 0], "max": [1, 0]}, r"axis 1 has min 0.0 >= max 0.0"),
        (
            {"type": "polygon", "vertices": [[0, 0], [1, 0]]},
            r"obstacles\[0\]: a polygon needs at least 3 vertices",
        ),
        (
            {"type": "polygon", "vertices": [[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]]},
            r"obstacles\[0\]: the polygon is not strictly convex: vertex \[1.0, 0.5\] makes a reflex",
        ),
        ({"type": "polygon", "vertices": [[0, 0], [1, 0], [2, 0], [1, 1]]}, r"straight angle \(collinear"),
        ({"type": "polygon", "vertices": [[0, 0], [1, 1], [2, 2]]}, r"zero area"),
        ({"type": "polygon", "vertices": [[0, 0], [1, 0], [1, 0], [0, 1]]}, r"vertices 1 and 2 coincide"),
        ({"type": "polygon", "vertices": "square"}, r"vertices must be a list of \[x, y\] pairs"),
        (
            {"type": "polygon", "vertices": [[0, 0], [1, 0], [0, True]]},
            r"vertices\[2\]\[1\] must be a number",
        ),
    ],
)
def test_bad_obstacles_name_the_key_path(obstacle, message):
    with pytest.raises(InputError, match=message):
        World.from_dict({"dim": 2, "obstacles": [obstacle]})


def test_star_polygon_is_refused():
    a = 4 * np.pi * np.arange(5) / 5  # a pentagram: every turn is a left turn
    star = np.stack([np.cos(a), np.sin(a)], axis=1).tolist()
    with pytest.raises(InputError, match=r"obstacles\[0\]: the polygon crosses itself"):
        World.from_dict({"dim": 2, "obstacles": [{"type": "polygon", "vertices": star}]})


def test_bad_world_files(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        World.from_file(tmp_path / "missing.yaml")
    (tmp_path / "bad.yaml").write_text("dim: [2\n")
    with pytest.raises(InputError, match="is not valid YAML"):
        World.from_file(tmp_path / "bad.yaml")
    (tmp_path / "nodim.yaml").write_text("obstacles: []\n")
    with pytest.raises(InputError, match="missing key 'dim'"):
        World.from_file(tmp_path / "nodim.yaml")
    for text, msg in (
        ("dim: 4\n", r"dim must be 2 or 3. Got 4"),
        ("dim: true\n", r"dim must be 2 or 3. Got True"),
        ("dim: 2\nobstacle: []\n", r"unknown key\(s\) 'obstacle'"),
        ("dim: 2\nobstacles: {type: circle}\n", r"obstacles must be a list"),
        ("- 1\n", r"must be a mapping"),
    ):
        (tmp_path / "w.yaml").write_text(text)
        with pytest.raises(InputError, match=msg):
            World.from_file(tmp_path / "w.yaml")
    assert World.from_dict({"dim": "3"}).dim == 3
    assert World.from_dict({"dim": 2, "obstacles": None}).n_obstacles == 0


def test_direct_construction_is_validated():
    with pytest.raises(InputError, match="The 'dim' of a World must be 2 or 3. Got 1"):
        World(1)
    with pytest.raises(InputError, match=r"obstacles\[0\] \(sphere\) is 3-D but the world has dim 2"):
        World(2, (Sphere(np.zeros(3), 1.0),))
    with pytest.raises(InputError, match=r"obstacles\[0\].radius must be positive"):
        World(2, (Circle(np.zeros(2), 0.0),))
    with pytest.raises(InputError, match="not strictly convex"):
        World(2, (Polygon(np.array([[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]])),))
    w = World(3, (Box(np.zeros(3), np.ones(3)),))
    assert w.signed_distance(np.array([0.5, 0.5, 2.0])).tolist() == [1.0]


# ---------------------------------------------------------------------- starts and sampling
def test_check_starts_names_the_robots(world2):
    ok = np.array([[6.0, 6.0], [9.0, 1.0]])
    world2.check_starts(ok, 0.5)
    bad = np.array([[6.0, 6.0], [3.0, 5.5], [9.0, 1.0], [1.0, 1.0]])
    with pytest.raises(
        InputError,
        match=r"2 start position\(s\) overlap an obstacle \(robot radius 0.6\): robots 1, 3; "
        r"robot 1 is at signed distance 0.5 from obstacle 0; "
        r"robot 3 is at signed distance -1 from obstacle 1",
    ):
        world2.check_starts(bad, 0.6)
    with pytest.raises(InputError, match=r"shape \(n_robots, 2\)"):
        world2.check_starts(np.zeros(2), 0.1)


def test_sample_free_is_uniform_outside_and_reproducible(world2):
    box = [[0.0, 0.0], [10.0, 10.0]]
    a = world2.sample_free(200, box, np.random.default_rng(3), robot_radius=0.2)
    b = world2.sample_free(200, box, 3, robot_radius=0.2)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (200, 2) and np.all((a >= 0) & (a <= 10))
    assert np.min(world2.signed_distance(a)) >= 0.2
    world2.check_starts(a, 0.2)
    c = world2.sample_free(30, box, 4, robot_radius=0.2, min_separation=0.5)
    d = np.linalg.norm(c[:, None] - c[None], axis=2)
    assert np.min(d[np.triu_indices(30, 1)]) >= 0.5


def test_sample_free_fails_clearly_when_space_is_too_small(world2):
    with pytest.raises(InputError, match=r"could not place robot 0 of 3 in 50 draws: .* is too small"):
        world2.sample_free(3, [[0.5, 0.5], [1.0, 1.0]], 0, robot_radius=0.1, max_tries=50)
    with pytest.raises(
        InputError, match=r"'box' parameter of sample_free must be \[lo, hi\] of shape \(2, 2\)"
    ):
        world2.sample_free(3, [[0.0, 0.0], [0.0, 1.0]], 0)
