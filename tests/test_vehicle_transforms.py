"""The unicycle's look-ahead map against a numerical derivative of the kinematics."""

import numpy as np
import pytest

from newtonform.vehicles.transforms import (
    centre_from_look_ahead,
    look_ahead_point,
    si_to_unicycle,
    unicycle_to_si,
)


def test_round_trip():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(50, 2))
    heading = rng.uniform(-np.pi, np.pi, 50)
    v, w = si_to_unicycle(u, heading, 0.05)
    assert np.allclose(unicycle_to_si(v, w, heading, 0.05), u)
    p = rng.normal(size=(50, 2))
    assert np.allclose(centre_from_look_ahead(look_ahead_point(p, heading, 0.3), heading, 0.3), p)


def test_look_ahead_point_moves_with_the_commanded_velocity():
    # Integrate the unicycle finely under constant (v, omega) computed for u at t=0
    # and compare the look-ahead point's initial velocity with u (finite difference).
    u = np.array([0.3, -0.7])
    heading, p, ahead = 0.4, np.array([1.0, 2.0]), 0.1
    v, w = si_to_unicycle(u, heading, ahead)
    h = 1e-6
    p1 = p + h * v * np.array([np.cos(heading), np.sin(heading)])
    q0 = look_ahead_point(p, heading, ahead)
    q1 = look_ahead_point(p1, heading + h * w, ahead)
    assert np.allclose((q1 - q0) / h, u, atol=1e-5)


def test_distance_must_be_positive():
    with pytest.raises(ValueError, match="look-ahead distance"):
        si_to_unicycle(np.zeros(2), 0.0, 0.0)
