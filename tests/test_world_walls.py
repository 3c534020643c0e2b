"""Walls and the arena of a World: parsing, arrays, distances, and the filter keeping robots inside."""

import numpy as np
import pytest

from newtonform import InputError
from newtonform.safety import OK, filter_moves
from newtonform.world import World

ARENA = {
    "dim": 2,
    "arena": {"min": [-1.6, -1.0], "max": [1.6, 1.0]},
    "walls": [{"normal": [3, 4], "offset": 5}],
}


def test_walls_and_arena_parse_and_round_trip(tmp_path):
    w = World.from_dict(ARENA)
    want = [[-1, 0, 1.6], [1, 0, 1.6], [0, -1, 1.0], [0, 1, 1.0], [0.6, 0.8, 1.0]]
    np.testing.assert_allclose(w.wall_arrays(), want)
    assert w.n_walls == 5 and w.n_obstacles == 0
    np.testing.assert_allclose(w.wall_distance([[0.0, 0.0]]), [[1.6, 1.6, 1.0, 1.0, 1.0]])
    again = World.from_dict(w.to_dict())
    np.testing.assert_array_equal(again.wall_arrays(), w.wall_arrays())
    assert again.fingerprint() == w.fingerprint() != World(2).fingerprint()
    f = tmp_path / "w.yaml"
    f.write_text("dim: 2\narena: {min: [0, 0], max: [2, 1]}\n")
    assert World.from_file(f).n_walls == 4


@pytest.mark.parametrize(
    "data,match",
    [
        ({"dim": 2, "walls": [{"normal": [0, 0], "offset": 1}]}, "non-zero"),
        ({"dim": 2, "walls": [{"normal": [1, 0]}]}, "missing key 'offset'"),
        ({"dim": 2, "walls": [{"normal": [1, 0], "offset": 1, "side": 2}]}, "unknown key"),
        ({"dim": 2, "arena": {"min": [1, 0], "max": [0, 1]}}, "max must exceed min"),
        ({"dim": 2, "walls": {"normal": [1, 0]}}, "walls must be a list"),
    ],
)
def test_bad_walls_are_refused(data, match):
    with pytest.raises(InputError, match=match):
        World.from_dict(data)


def test_filter_keeps_robots_inside_the_arena():
    # robots driven at the walls stop at robot_radius + margin from them (linear rows, gamma 1)
    w = World.from_dict({"dim": 2, "arena": {"min": [-1.0, -1.0], "max": [1.0, 1.0]}})
    x = np.array([[[0.0, 0.0], [0.5, 0.5], [-0.5, 0.2]]])
    u = np.array([[[0.1, 0.0], [0.07, 0.07], [-0.1, 0.0]]])
    lam = np.full((1, 3), 0.1)
    for _ in range(60):
        moves, status = filter_moves(x, u, lam, robot_radius=0.05, margin=0.0, gamma=1.0, world=w)
        assert status.tolist() == [OK]
        x = x + moves
    assert np.all(np.abs(x) <= 0.95 + 1e-9)
    assert np.max(np.abs(x)) > 0.95 - 1e-6  # they reach the walls
