"""Five-bar kinematics: round trips, the Jacobian against finite differences, torque near the
singular pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimation.errors import ConfigError
from haptics.planar.kinematics import FiveBar, PantographParams

GRID = [(x, y) for x in np.linspace(-0.05, 0.05, 5) for y in np.linspace(0.05, 0.13, 5)]


@pytest.mark.parametrize(("x", "y"), GRID)
def test_forward_of_inverse_is_the_point(x, y):
    kin = FiveBar()
    q = kin.inverse(x, y)
    # float64 trigonometry through a square root: a few ulps of metres
    assert kin.forward(*q) == pytest.approx((x, y), abs=1e-12)
    assert kin.inverse(*kin.forward(*q)) == pytest.approx(q, abs=1e-10)


@pytest.mark.parametrize(("x", "y"), GRID)
def test_jacobian_matches_central_differences(x, y):
    kin = FiveBar()
    q = np.array(kin.inverse(x, y))
    h = 1e-6
    numeric = np.column_stack([(np.array(kin.forward(*(q + h * e))) - np.array(kin.forward(*(q - h * e)))) / (2 * h)
                               for e in np.eye(2)])
    # central differences err by J''' h^2 / 6: (1e-6)^2 times link-length scale, far below 1e-8 m/rad
    np.testing.assert_allclose(kin.jacobian(*q), numeric, atol=1e-8)


def test_per_tick_path_is_j_and_j_transpose_away_from_the_singularity():
    kin = FiveBar()
    q = kin.inverse(0.02, 0.1)
    jac = kin.jacobian(*q)
    kin.solve(*q)
    kin.velocity(0.3, -0.7)
    np.testing.assert_allclose([kin.vx, kin.vy], jac @ [0.3, -0.7], rtol=1e-12)
    kin.torques(1.5, -2.0)
    np.testing.assert_allclose([kin.tau1, kin.tau2], jac.T @ [1.5, -2.0], rtol=1e-12)


def test_torque_stays_bounded_through_the_singular_pose():
    """Spread the elbows until the distal links are collinear (det A -> 0, the end effector between
    the elbows): the undamped J^T F grows as 1/det, the rendered torque stays under the documented
    bound and keeps its direction. The default geometry cannot get there (d + 2 l1 < 2 l2): 6 cm
    between the motors can."""
    params = PantographParams(motor_spacing_m=0.06)
    kin = FiveBar(params)
    # symmetric arms q1 = pi - a, q2 = a; collinear when d + 2 l1 cos a = 2 l2
    a = math.acos((2 * params.distal_m - params.motor_spacing_m) / (2 * params.proximal_m))
    bound = kin.torque_bound(1.0)
    peaks = []
    for gap in np.geomspace(1e-2, 1e-9, 30):
        q = (math.pi - a - gap, a + gap)
        kin.solve(*q)
        assert not kin.unreachable
        # 1 N across the distal links: the direction the singular pose cannot resist
        force = (-kin.u1y, kin.u1x)
        kin.torques(*force)
        damped = math.hypot(kin.tau1, kin.tau2)
        undamped = np.linalg.solve(np.array([[kin.u1x, kin.u1y], [kin.u2x, kin.u2y]]).T, force) * [kin.b1, kin.b2]
        assert damped <= bound
        if abs(kin.det) < params.singular_det:
            # same direction, scaled by det^2 / eps^2
            np.testing.assert_allclose([kin.tau1, kin.tau2], undamped * kin.det**2 / params.singular_det**2,
                                       rtol=1e-9, atol=1e-15)
        peaks.append(np.linalg.norm(undamped))
    assert max(peaks) > 100 * bound  # what it would have been


def test_bad_geometry_and_points_name_the_field():
    with pytest.raises(ConfigError, match="distal_m"):
        PantographParams(distal_m=0.01, motor_spacing_m=0.05)
    with pytest.raises(ConfigError, match="singular_det"):
        PantographParams(singular_det=1.5)
    with pytest.raises(ConfigError, match="position"):
        FiveBar().inverse(0.0, 0.3)


def test_positions_of_arrays_are_solve_pose_by_pose():
    # 6 cm between the motors: the elbows can be 0.2 m apart, beyond 2 l2, where the links cannot close
    kin = FiveBar(PantographParams(motor_spacing_m=0.06))
    rng = np.random.default_rng(7)
    q = np.array([kin.inverse(x, y) for x, y in GRID])
    # the grid's poses, poses round them, and one with the elbows 0.2 m apart
    q1 = np.concatenate([q[:, 0], q[:, 0] + rng.uniform(-0.3, 0.3, q.shape[0]), [math.pi]])
    q2 = np.concatenate([q[:, 1], q[:, 1] + rng.uniform(-0.3, 0.3, q.shape[0]), [0.0]])
    x, y = kin.positions(q1, q2)
    expected = []
    for a, b in zip(q1, q2, strict=True):
        kin.solve(float(a), float(b))
        expected.append((kin.x, kin.y))
    assert kin.unreachable  # the last pose is clamped
    # the same arithmetic; numpy's cos and sin may differ from math's by an ulp: 1e-15 m
    np.testing.assert_allclose(np.column_stack([x, y]), expected, rtol=0, atol=1e-15)
