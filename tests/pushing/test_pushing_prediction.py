"""The push rollout against the kinematic closed loop it stands for."""

import math

import numpy as np
import pytest

from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.kinematic import (
    CameraConfig,
    KinematicConfig,
    run_kinematic,
)
from push_servo.pushing.push_direction import choose_push_direction
from push_servo.pushing.push_prediction import (
    choose_predicted_direction,
    goal_in_current_frame,
    predict_push,
)

GAINS = PolarGains(0.25, 1.4, 0.6)
SIZE = (0.40, 0.30)


def _config(start, **kw):
    return KinematicConfig(
        gains=GAINS,
        camera=CameraConfig(
            position_m=[1.30, 0.075, 1.35],
            look_at_m=[0.5, 0.075, 0.0],
            focal_px=560.0,
        ),
        start_pose=list(start),
        goal_pose=[0.74, 0.0, 90.0],
        mu=0.3,
        max_pusher_lever_m=0.12,
        omega_lever="lateral",
        k_e=0.0,
        duration=40.0,
        dt=0.08,
        **kw,
    )


def _first_push(result) -> dict:
    """``predict_push``'s inputs for the kinematic loop's push: its first
    image, the target image and its plan."""
    return dict(
        corners=result.corners_image[0],
        target_corners=result.target_corners,
        size=SIZE,
        y_obj=result.direction.y_obj,
        pushing_obj=result.pushing_obj,
        gains=GAINS,
    )


@pytest.mark.parametrize(
    "start", [(0.52, 0.04, 98.0), (0.56, 0.05, 125.0), (0.60, -0.10, 60.0)]
)
def test_prediction_equals_the_kinematic_loop(start):
    """The rollout sees only the image (no camera) and still reproduces the
    kinematic loop, converged or not, since H_0 images the table plane."""
    result = run_kinematic(config=_config(start))
    pose = result.pose_W[-1]
    position = np.hypot(pose[0] - 0.74, pose[1])
    yaw = math.degrees(pose[2]) - 90.0
    dut = predict_push(**_first_push(result))
    assert dut.position_error == pytest.approx(position, abs=1e-4)
    assert dut.yaw_error_deg == pytest.approx(yaw, abs=0.01)
    assert dut.converges == (position < 0.005 and abs(yaw) < 1.0)


def test_goal_in_current_frame_is_the_relative_pose():
    start, goal = (0.52, 0.04, 98.0), (0.74, 0.0, 90.0)
    result = run_kinematic(config=_config(start))
    got = goal_in_current_frame(
        corners=result.corners_image[0],
        target_corners=result.target_corners,
        size=SIZE,
    )
    yaw0 = math.radians(start[2])
    d = np.array(goal[:2]) - start[:2]
    R = np.array(
        [[math.cos(yaw0), math.sin(yaw0)], [-math.sin(yaw0), math.cos(yaw0)]]
    )
    np.testing.assert_allclose(got[:2], R @ d, atol=1e-9)
    assert math.degrees(got[2]) == pytest.approx(goal[2] - start[2], abs=1e-7)


def test_choice_converges_where_the_cheapest_direction_does_not():
    """A start (found with the kinematic loop) where the least-cost
    direction stalls on the turn bound and another pushable one parks."""
    start = (0.6111, -0.024, 132.0)
    config = _config(start)
    result = run_kinematic(config=config)
    cheapest = choose_push_direction(
        corners=result.corners_image[0],
        target_corners=result.target_corners,
        gains=GAINS,
        size=SIZE,
        mu=0.3,
        delta_gamma=math.radians(10.0),
        max_lever=0.12,
    )
    dut = choose_predicted_direction(
        choice=cheapest,
        corners=result.corners_image[0],
        target_corners=result.target_corners,
        size=SIZE,
        mu=0.3,
        delta_gamma=math.radians(10.0),
        max_lever=0.12,
        gains=GAINS,
    )
    first = predict_push(
        corners=result.corners_image[0],
        target_corners=result.target_corners,
        size=SIZE,
        y_obj=cheapest.y_obj,
        pushing_obj=np.stack(
            [cheapest.pushing.p_left, cheapest.pushing.p_right]
        ),
        gains=GAINS,
    )
    assert not first.converges
    assert dut.prediction.converges
    assert not dut.cheapest
    fixed = run_kinematic(
        config=_config(
            start,
            direction="fixed",
            fixed_direction_deg=math.degrees(dut.theta),
        )
    )
    pose = fixed.pose_W[-1]
    assert np.hypot(pose[0] - 0.74, pose[1]) < 0.005


def test_a_box_that_turns_less_than_the_law_asks_is_predicted_so():
    """With ``turn_efficiency`` e the rollout's box turns at e times the
    law's turn; from a start that asks for turning, the push predicted to
    park with e = 1 is predicted not to (the box passes beside its
    goal), and its end lies farther off."""
    result = run_kinematic(config=_config((0.56, 0.05, 125.0)))
    kw = _first_push(result)
    ideal = predict_push(**kw)
    less = predict_push(**kw, turn_efficiency=0.5)
    assert ideal.converges and not less.converges
    assert less.position_error > 4 * ideal.position_error
