"""lateral_displacement against rigid motions seen through a homography."""

import math

import numpy as np
import pytest

from push_servo.pushing.lateral_slip import lateral_displacement

# A projective view of the table plane (metres -> pixels), not affine.
H_IW = np.array([[520.0, 40.0, 320.0], [-30.0, 480.0, 240.0], [0.05, 0.3, 1.0]])


def _pose_map(x, y, yaw):
    """Object coordinates -> plane coordinates for a box at (x, y, yaw)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def _homography(pose):
    return H_IW @ _pose_map(*pose)


@pytest.mark.parametrize("p_ref", [(0.0, 0.0), (0.0, 0.15)])
def test_matches_the_rigid_motion(p_ref):
    """The sideways part of p_ref's displacement, in the earlier frame."""
    y_obj = np.array([-0.2, -1.0]) / math.hypot(0.2, 1.0)
    x_obj = np.array([y_obj[1], -y_obj[0]])
    rng = np.random.default_rng(3)
    for _ in range(10):
        before = np.array([0.6, 0.05, 1.4]) + rng.uniform(-0.1, 0.1, 3)
        after = before + rng.uniform(-0.02, 0.02, 3)
        dut = lateral_displacement(
            H_prev=_homography(before),
            H_now=_homography(after),
            y_obj=y_obj,
            p_ref=p_ref,
        )
        T = np.linalg.inv(_pose_map(*before)) @ _pose_map(*after)
        moved = T[:2, :2] @ np.asarray(p_ref) + T[:2, 2]
        expected = (moved - np.asarray(p_ref)) @ x_obj
        assert dut == pytest.approx(expected, abs=1e-9)
        assert abs(expected) > 1e-5  # the case is not trivial


def test_motion_along_the_axis_is_not_slip():
    """A push straight along y (and a turn about p_ref) slips by 0."""
    yaw = 0.7
    y_obj = np.array([0.0, -1.0])
    before = np.array([0.6, 0.0, yaw])
    # 3 cm along the box's -y axis, in the plane: R(yaw) (0, -0.03).
    step = np.array([math.sin(yaw), -math.cos(yaw)]) * 0.03
    after = np.array([0.6 + step[0], step[1], yaw + 0.05])
    dut = lateral_displacement(
        H_prev=_homography(before), H_now=_homography(after), y_obj=y_obj
    )
    assert dut == pytest.approx(0.0, abs=1e-9)
