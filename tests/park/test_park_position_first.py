"""Position first (issue 14): a box beside its goal, which no push towards
the goal pose parks, is turned, pushed to the goal's position with the
heading it has, and turned at the goal."""

import dataclasses as dc
import math

import numpy as np
from park_test_helpers import Bench

from push_servo.park import planner
from push_servo.park.approach import retreat_step, wait_step
from push_servo.park.in_view import push_target
from push_servo.park.phases import Phase, initial_state, polar_gains
from push_servo.park.planner import Move, plan
from push_servo.park.position_first import reheaded_target
from push_servo.pushing.box_rotation import turn_since
from push_servo.pushing.polar_state import apply_homography, object_homography

GOAL = (0.74, 0.0, 90.0)  # the default goal
BESIDE = (0.70, 0.04, 90.0)  # 4 cm short of it and 4 cm beside it


def _plan(bench, pose, *, may_turn) -> Move:
    size = bench.size[:2]
    corners, _ = bench.corners(pose=pose)
    move = plan(
        corners=corners,
        H_IO=object_homography(corners=corners, size=size),
        target_corners=bench.models.target_corners,
        p_arms=bench.frame(t=0.0, pose=pose).markers,
        size=size,
        gains=polar_gains(bench.setup.config),
        config=bench.setup.config,
        may_turn=may_turn,
    )
    assert isinstance(move, Move)
    return move


def _centre(corners, size):
    H = object_homography(corners=corners, size=size)
    return apply_homography(H=H, p=np.zeros(2))


def test_the_reheaded_target_is_the_goal_with_the_box_heading():
    bench = Bench()
    size = bench.size[:2]
    corners, _ = bench.corners(pose=(0.62, 0.05, 90.0 + 33.0))
    target = bench.models.target_corners
    dut, angle = reheaded_target(
        corners=corners, target_corners=target, size=size
    )
    assert math.degrees(angle) == np.clip(math.degrees(angle), 32.0, 34.0)
    H = object_homography(corners=dut, size=size)
    assert abs(turn_since(H_then=H, corners=corners, size=size)) < 1e-9
    np.testing.assert_allclose(
        _centre(dut, size), _centre(target, size), atol=1e-9
    )


def test_a_box_beside_its_goal_is_turned_pushed_and_turned(monkeypatch):
    """From ``BESIDE`` no push towards the goal pose is predicted to park
    the box, and no turn and push either (the law would have to take out
    the heading in 4 cm). Position first: turn 45 deg, push to the goal's
    position keeping that heading, turn back at the goal; each step the
    planner's, each predicted to reach its target."""
    bench = Bench()
    first = _plan(bench, BESIDE, may_turn=True)
    assert first.turn is not None and first.prediction[0] > 0.5
    turned = first.turn.sense * math.degrees(first.turn.angle)
    assert abs(turned + 45.0) < 1e-6  # the search's grid

    after_turn = (BESIDE[0], BESIDE[1], BESIDE[2] + turned)
    push = _plan(bench, after_turn, may_turn=False)
    assert push.turn is None and push.prediction[0] > 0.5
    assert abs(math.degrees(push.target_turn) - turned) < 0.5
    assert push.prediction[1] < 0.002  # m from the turned target

    at_goal = (GOAL[0], GOAL[1], GOAL[2] + turned)
    final = _plan(bench, at_goal, may_turn=True)
    assert final.turn is not None and final.target_turn == 0.0
    back = final.turn.sense * math.degrees(final.turn.angle)
    assert abs(back + turned) < 0.5

    monkeypatch.setattr(planner, "position_first", lambda **_: None)
    assert _plan(bench, BESIDE, may_turn=True).prediction[0] < 0.5


def test_the_supervisor_pushes_to_the_turned_target_then_plans_the_turn():
    """The push's target (the ``target_corners`` the law is given) is the
    goal turned to the box's heading; the push settled there, the retreat
    plans again (the final turn) where a push to the goal itself ends the
    episode."""
    bench = Bench()
    size = bench.size[:2]
    pose = (BESIDE[0], BESIDE[1], BESIDE[2] - 45.0)
    frame = bench.frame(t=0.0, pose=pose)
    after_turn = dc.replace(
        initial_state(), moves=1, turned=True, turns_in_a_row=1
    )
    state, phase = wait_step(frame, after_turn, bench.setup)
    assert phase == Phase.LIFT and not state.turning
    assert abs(math.degrees(state.target_turn) + 45.0) < 0.5
    target = push_target(
        models=bench.models, transfer=None, turn=state.target_turn
    )
    H_T = object_homography(corners=target, size=size)
    turn = turn_since(H_then=H_T, corners=frame.corners_left, size=size)
    assert abs(math.degrees(turn)) < 0.5

    at_goal = bench.frame(t=1.0, pose=(GOAL[0], GOAL[1], GOAL[2] - 45.0))
    settled = dc.replace(state.copy(), phase=Phase.RETREAT, clock=1e3)
    _, phase = retreat_step(at_goal, settled, bench.setup)
    assert phase == Phase.WAIT
    settled.target_turn = 0.0
    _, phase = retreat_step(at_goal, settled, bench.setup)
    assert phase == Phase.DONE
