"""plan_two_pushes against the kinematic loop on a start one push cannot
park (campaign seed 1: 0.20 m short of the goal, 32 deg off in yaw)."""

import math

import numpy as np
import pytest

from push_servo.park.campaign import campaign_scenario
from push_servo.park.supervisor import arms_side_predicate, polar_gains
from push_servo.pushing.kinematic import (
    CameraConfig,
    KinematicConfig,
    box_corners_world,
    make_camera,
    run_kinematic,
)
from push_servo.pushing.polar_state import apply_homography, object_homography
from push_servo.pushing.push_direction import choose_push_direction
from push_servo.pushing.push_plan import plan_two_pushes
from push_servo.pushing.push_prediction import choose_predicted_direction


@pytest.fixture(scope="module")
def case():
    scenario = campaign_scenario(seed=1)[0]
    park, head, box = scenario.park, scenario.stereo_head, scenario.box
    camera = CameraConfig(
        position_m=list(head.position),
        look_at_m=list(head.look_at),
        roll_deg=head.roll_deg,
        focal_px=head.focal_px,
    )
    H_IW = make_camera(config=camera).plane_homography()
    size = tuple(box.size[:2])

    def image(pose_deg):
        x, y, yaw = pose_deg
        pose = np.array([x, y, math.radians(yaw)])
        return apply_homography(
            H=H_IW, p=box_corners_world(pose=pose, size=size)
        )

    # The arms' side: two points near the arm bases, in the image.
    p_arms = apply_homography(H=H_IW, p=np.array([[0.3, 0.3], [0.3, -0.3]]))
    rules = dict(
        size=size,
        mu=park.mu,
        delta_gamma=math.radians(park.delta_gamma_deg),
        max_lever=None,
        gains=polar_gains(park),
    )
    return dict(
        scenario=scenario,
        camera=camera,
        image=image,
        rules=rules,
        reachable=lambda H: arms_side_predicate(
            H_IO=H, p_arms=p_arms, cone_deg=park.arm_side_cone_deg
        ),
    )


def _kinematic_push(case, *, start, goal, theta):
    """One push in the kinematic loop (true camera, world poses, deg)."""
    park, box = case["scenario"].park, case["scenario"].box
    config = KinematicConfig(
        gains=polar_gains(park),
        camera=case["camera"],
        start_pose=list(start),
        goal_pose=list(goal),
        box_size_m=list(box.size[:2]),
        nominal_box_size_m=list(box.size[:2]),
        mu=park.mu,
        delta_gamma_deg=park.delta_gamma_deg,
        k_e=0.0,
        omega_lever=park.omega_lever,
        direction="fixed",
        fixed_direction_deg=math.degrees(theta),
        dt=0.08,
        duration=40.0,
    )
    result = run_kinematic(config=config)
    assert result.feasible, result.reason
    x, y, yaw = result.pose_W[-1]
    return [x, y, math.degrees(yaw)]


def test_one_push_is_predicted_to_fail(case):
    box = case["scenario"].box
    corners, target = case["image"](box.start), case["image"](box.goal)
    H = object_homography(corners=corners, size=case["rules"]["size"])
    choice = choose_push_direction(
        corners=corners,
        target_corners=target,
        reachable=case["reachable"](H),
        **case["rules"],
    )
    best = choose_predicted_direction(
        choice=choice, corners=corners, target_corners=target, **case["rules"]
    )
    assert best is not None and not best.prediction.converges


def test_two_pushes_park_the_box_in_the_kinematic_loop(case):
    """The plan (made from the image alone) is replayed in the kinematic
    loop with the true camera: the two pushes end within 1 cm and 2 deg."""
    box = case["scenario"].box
    corners, target = case["image"](box.start), case["image"](box.goal)
    plan = plan_two_pushes(
        corners=corners,
        target_corners=target,
        reachable=case["reachable"],
        lever=case["scenario"].park.omega_lever,
        turn_fractions=(1.0,),
        along_fractions=(0.4,),
        lateral_m=(0.05,),
        **case["rules"],
    )
    assert plan is not None
    assert plan.second.prediction.converges
    # The intermediate pose in the world: the start composed with it.
    x0, y0, yaw0 = box.start
    c, s = math.cos(math.radians(yaw0)), math.sin(math.radians(yaw0))
    px, py, pyaw = plan.intermediate_pose
    intermediate = [
        x0 + c * px - s * py,
        y0 + s * px + c * py,
        yaw0 + math.degrees(pyaw),
    ]
    middle = _kinematic_push(
        case, start=box.start, goal=intermediate, theta=plan.first.theta
    )
    end = _kinematic_push(
        case, start=middle, goal=box.goal, theta=plan.second.theta
    )
    position = math.hypot(end[0] - box.goal[0], end[1] - box.goal[1])
    yaw = (end[2] - box.goal[2] + 180.0) % 360.0 - 180.0
    assert position < 0.01
    assert abs(yaw) < 2.0
