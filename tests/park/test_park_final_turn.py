"""The planner's final turn (issue 14): a box at its goal's position with
its heading off is turned in place to the goal heading, not pushed."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from park_test_helpers import Bench, plan_at

from push_servo.park.goal_position import AT_GOAL_M, goal_offset_m
from push_servo.park.phases import polar_gains
from push_servo.park.planner import (
    AT_GOAL_NO_TURN,
    AT_GOAL_NO_TURN_NOW,
    NO_PROGRESS,
    Refused,
    heading_turn,
    plan,
)
from push_servo.park.reach import ArmBase, reach_test
from push_servo.park.top_plane import Plane
from push_servo.park.turn_phase import turn_tolerance
from push_servo.pushing.polar_state import object_homography
from push_servo.scene.scenario import ParkConfig
from push_servo.stereo.rig import StereoRig

# The default goal (0.74, 0, 90).
GOAL = (0.74, 0.0, 90.0)


@pytest.mark.parametrize("offset", [(0.004, 0.0), (-0.002, 0.003), (0, 0)])
def test_the_goal_offset_is_metric(offset):
    """The box's centre ``offset`` (m, world) from the goal's, the heading
    right: the image gives the distance back to 0.1 mm (the box top and
    the goal are projected exactly; the homographies are fitted)."""
    pose = (GOAL[0] + offset[0], GOAL[1] + offset[1], GOAL[2])
    _, H_IO, target = plan_at(pose)
    dut = goal_offset_m(H_IO=H_IO, target_corners=target)
    assert dut == pytest.approx(math.hypot(*offset), abs=1e-4)


@pytest.mark.parametrize("degrees", [2.6, -4.0, 12.0])
def test_at_the_goal_position_the_heading_is_turned_in_place(degrees):
    """2 mm from the goal, the heading ``degrees`` off: the move is a turn
    in place by that angle (to 0.1 deg), the push after it never made
    (its verdict says the turn alone parks the box)."""
    pose = (GOAL[0] + 0.002, GOAL[1], GOAL[2] + degrees)
    move, _, _ = plan_at(pose)
    assert not isinstance(move, Refused)
    assert move.turn is not None
    turned = math.degrees(move.turn.sense * move.turn.angle)
    assert abs(turned) == pytest.approx(abs(degrees), abs=0.1)
    np.testing.assert_allclose(move.prediction, [1.0, 0.0, 0.0, 0.0])


def test_no_push_at_the_goal_position_right_after_a_turn():
    """Right after a turn (``may_turn`` False) a box at its goal's
    position with the heading still off is refused, not pushed: the
    supervisor then turns again or ends (``approach.next_move``)."""
    move, _, _ = plan_at(
        (GOAL[0], GOAL[1] + 0.002, GOAL[2] + 3.0), may_turn=False
    )
    assert isinstance(move, Refused)
    assert move.reason == AT_GOAL_NO_TURN_NOW


def test_at_the_goal_position_out_of_the_arms_reach_is_refused_so():
    """At the goal's position with the heading 3 deg off and no contact
    within the arms' reach: refused with that reason (wide seed 1000 ended
    so, 3.8 mm and 2.1 deg off, its couple's side faces out of reach),
    not pushed."""
    move, _, _ = plan_at(
        (GOAL[0], GOAL[1] + 0.002, GOAL[2] + 3.0),
        within_reach=lambda arm, points: False,
    )
    assert isinstance(move, Refused)
    assert move.reason == AT_GOAL_NO_TURN


def test_off_the_goal_position_the_planner_pushes():
    """Beyond ``AT_GOAL_M`` the final turn is not planned: 3 cm short of
    the goal with the heading 3 deg off, the move is a push."""
    move, H_IO, target = plan_at((GOAL[0] - 0.03, GOAL[1], GOAL[2] + 3.0))
    assert goal_offset_m(H_IO=H_IO, target_corners=target) > AT_GOAL_M
    assert not isinstance(move, Refused)
    assert move.turn is None


@pytest.mark.parametrize(
    "angle, expected",
    [(30.0, 3.0), (12.0, 3.0), (8.0, 2.0), (2.6, 1.0), (0.5, 1.0)],
)
def test_a_turn_is_done_within_a_quarter_of_its_angle(angle, expected):
    """``turn_tolerance``: a quarter of the turn, between ``phi_tol_deg``
    (1) and ``turn_tol_deg`` (3)."""
    config = Bench().setup.config
    dut = turn_tolerance(angle=math.radians(angle), config=config)
    assert math.degrees(dut) == pytest.approx(expected)


def _heading_turn(pose, **kw):
    bench = Bench()
    size = bench.size[:2]
    corners, _ = bench.corners(pose=pose)
    H_IO = object_homography(corners=corners, size=size)
    return heading_turn(
        H_IO=H_IO,
        target_corners=bench.models.target_corners,
        p_arms=bench.frame(t=0.0, pose=pose).markers,
        size=size,
        config=bench.setup.config,
        **kw,
    )


@pytest.mark.parametrize("degrees", [10.6, -6.0])
def test_the_last_resort_turn_takes_the_heading_and_keeps_the_offset(
    degrees,
):
    """7 mm from the goal's position (beyond ``AT_GOAL_M``) with the
    heading off: the last resort before a refusal turns the box in place
    by the heading error (to 0.1 deg) and predicts the offset that is
    left (the ground truth's 7 mm, to 0.1 mm) with no yaw error."""
    pose = (GOAL[0] - 0.007, GOAL[1], GOAL[2] + degrees)
    assert 0.007 > AT_GOAL_M
    dut = _heading_turn(pose)
    assert dut is not None and dut.turn is not None
    turned = math.degrees(dut.turn.sense * dut.turn.angle)
    assert abs(turned) == pytest.approx(abs(degrees), abs=0.1)
    np.testing.assert_allclose(dut.prediction, [0, 0.007, 0, 0], atol=1e-4)


def test_no_last_resort_turn_for_a_heading_within_tolerance_or_out_of_reach():
    config = Bench().setup.config
    within = config.phi_tol_deg / 2
    assert _heading_turn((GOAL[0] - 0.007, GOAL[1], GOAL[2] + within)) is None
    pose = (GOAL[0] - 0.007, GOAL[1], GOAL[2] + 10.0)
    assert _heading_turn(pose, within_reach=lambda arm, p: False) is None


def _recorded_plan():
    """The planner's inputs at wide feasible seed 1002's third plan (a
    turn and a push made; projected features), from
    ``data/wide_1002_third_plan.json``: the box 6.1 mm and -2.4 deg off
    its goal (ground truth), just beyond ``AT_GOAL_M`` in the image."""
    data = json.loads(
        (
            Path(__file__).parent / "data" / "wide_1002_third_plan.json"
        ).read_text()
    )
    size = tuple(data["size"])
    corners = np.array(data["corners"])
    config = ParkConfig()
    reach = reach_test(
        bases=[
            ArmBase(**{k: np.array(v) for k, v in b.items()})
            for b in data["bases"]
        ],
        rig=StereoRig(**{k: np.array(v) for k, v in data["rig"].items()}),
        plane=Plane(n=np.array(data["plane"]["n"]), d=data["plane"]["d"]),
        height=data["height"],
    )
    return dict(
        corners=corners,
        H_IO=object_homography(corners=corners, size=size),
        target_corners=np.array(data["target_corners"]),
        p_arms=np.array(data["p_arms"]),
        size=size,
        gains=polar_gains(config),
        config=config,
        within_reach=reach,
    )


def test_a_push_predicted_to_end_where_the_box_stands_gives_way_to_a_turn():
    """Wide seed 1002's third plan: the push planned from there was
    predicted to end where the box stood (6 mm, -2.6 deg: it did, and
    the episode ended stalled), while the turn in place to the goal
    heading leaves 6 mm and no yaw error, which parks it. The planner
    takes the turn (its angle the heading error, to 0.1 deg). With no
    turn allowed, the push is predicted to end no nearer than the box
    stands, and the planner refuses it (step 8)."""
    inputs = _recorded_plan()
    dut = plan(**inputs, may_turn=True)
    assert not isinstance(dut, Refused) and dut.turn is not None
    heading = heading_turn(
        **{k: v for k, v in inputs.items() if k not in ("corners", "gains")}
    )
    assert heading is not None
    turned = math.degrees(dut.turn.sense * dut.turn.angle)
    expected = math.degrees(heading.turn.sense * heading.turn.angle)
    assert turned == pytest.approx(expected, abs=0.1)
    assert 2.0 < abs(turned) < 4.0
    offset = goal_offset_m(
        H_IO=inputs["H_IO"], target_corners=inputs["target_corners"]
    )
    np.testing.assert_allclose(dut.prediction, [0, offset, 0, 0], atol=1e-9)
    # Right after a turn (no turn allowed) the same image gives no move:
    # the push from here is predicted to end no nearer (step 8).
    push = plan(**inputs, may_turn=False)
    assert isinstance(push, Refused) and push.reason == NO_PROGRESS
