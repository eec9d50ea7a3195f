"""The planar hand's scripted intent: waypoints against a plain search of their legs."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from estimation.errors import ConfigError
from haptics.planar.hand import Waypoints

POINTS = ((0.2, 0.0, 0.09), (0.8, 0.0, 0.12), (1.5, 0.0, 0.12), (2.0, -0.01, 0.09), (2.8, 0.02, 0.12))


def plain(points, t):
    """The leg that holds ``t`` found by walking the legs in order, the cosine move on it."""
    if t <= points[0][0]:
        return points[0][1], points[0][2], 0.0, 0.0, 0.0, 0.0
    for (t0, x0, y0), (t1, x1, y1) in itertools.pairwise(points):
        if t < t1:
            s = math.pi * (t - t0) / (t1 - t0)
            blend, rate = 0.5 * (1.0 - math.cos(s)), 0.5 * math.pi * math.sin(s) / (t1 - t0)
            return x0 + (x1 - x0) * blend, y0 + (y1 - y0) * blend, (x1 - x0) * rate, (y1 - y0) * rate, 0.0, 0.0
    return points[-1][1], points[-1][2], 0.0, 0.0, 0.0, 0.0


def test_waypoints_are_the_plain_search_of_their_legs():
    intent = Waypoints(POINTS)
    # every tick of 3.5 s, and each waypoint's own time and its neighbouring floats
    times = [k * 1e-3 for k in range(3500)] + [math.nextafter(p[0], d) for p in POINTS for d in (-1, 1)] + [
        p[0] for p in POINTS]
    for t in times:
        assert intent(t) == plain(POINTS, t)  # the same arithmetic: equal to the last bit


def test_waypoints_are_continuous_and_at_rest_at_each_point():
    intent = Waypoints(POINTS)
    for t, x, y in POINTS:
        before, after = intent(math.nextafter(t, -1)), intent(t)
        # a cosine leg ends at its point with zero speed: within a few ulps of time of it
        np.testing.assert_allclose(before[:4], (x, y, 0.0, 0.0), atol=1e-12)
        np.testing.assert_allclose(after[:4], (x, y, 0.0, 0.0), atol=1e-12)


def test_bad_waypoints_name_the_field():
    with pytest.raises(ConfigError, match="points"):
        Waypoints(((1.0, 0.0, 0.0), (1.0, 0.0, 0.1)))
    with pytest.raises(ConfigError, match="points"):
        Waypoints(())
