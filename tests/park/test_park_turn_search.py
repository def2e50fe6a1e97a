"""The planner's turn search (issue 14): the smallest turn in place after
which one push is predicted to park the box."""

import math

import numpy as np
import pytest
from park_test_helpers import Bench

from push_servo.park.phases import polar_gains
from push_servo.park.planner import (
    TURN_SEARCH_DEG,
    TURN_SEARCH_STEP,
    Move,
    Refused,
    plan,
    search_turn,
)
from push_servo.pushing.box_rotation import rotated_point, turned_corners
from push_servo.pushing.polar_state import object_homography
from push_servo.pushing.push_prediction import predicted_error
from push_servo.pushing.pushing_points import object_to_image

# The default goal (0.74, 0, 90), the box 0.12 m short of it and turned
# 70 deg: one push cannot park it.
POSE = (0.62, 0.0, 20.0)


def _plan(bench, corners, *, may_turn):
    size = bench.size[:2]
    markers = bench.frame(t=0.0, pose=POSE).markers
    return plan(
        corners=corners,
        H_IO=object_homography(corners=corners, size=size),
        target_corners=bench.models.target_corners,
        p_arms=markers,
        size=size,
        gains=polar_gains(bench.setup.config),
        config=bench.setup.config,
        may_turn=may_turn,
    )


def _rules(bench):
    config = bench.setup.config
    return dict(
        gains=polar_gains(config),
        size=bench.size[:2],
        mu=config.mu,
        delta_gamma=math.radians(config.delta_gamma_deg),
        max_lever=None,
    )


def _search(pose):
    """(bench, size, corners, H_IO, search_turn's answer) for a box at
    ``pose`` with the arms at home."""
    bench = Bench()
    size = bench.size[:2]
    corners, _ = bench.corners(pose=pose)
    H_IO = object_homography(corners=corners, size=size)
    markers = bench.frame(t=0.0, pose=pose).markers
    found = search_turn(
        H_IO=H_IO,
        target_corners=bench.models.target_corners,
        p_arms=markers,
        size=size,
        config=bench.setup.config,
        rules=_rules(bench),
    )
    return bench, size, corners, H_IO, found


def test_the_search_finds_the_smallest_turn_that_parks():
    bench, size, corners, H_IO, found = _search(POSE)
    direct = _plan(bench, corners, may_turn=False)
    assert isinstance(direct, Refused) or direct.prediction[0] < 0.5
    assert found is not None
    turn, push, verdict = found
    assert verdict[0] > 0.5
    assert 0.0 < turn.angle <= math.radians(TURN_SEARCH_DEG)
    # Planned again on the image of the turned box, one push parks it.
    after = turned_corners(H_IO=H_IO, size=size, angle=turn.sense * turn.angle)
    again = _plan(bench, after, may_turn=False)
    assert isinstance(again, Move) and again.prediction[0] > 0.5
    # No smaller turn of the grid does.
    for deg in range(TURN_SEARCH_STEP, round(math.degrees(turn.angle)), 15):
        for sense in (1, -1):
            smaller = turned_corners(
                H_IO=H_IO, size=size, angle=math.radians(sense * deg)
            )
            move = _plan(bench, smaller, may_turn=False)
            assert isinstance(move, Refused) or move.prediction[0] < 0.5
    # The couple turns the box the way searched: no push's torque about
    # the centre has the other sign (the middle one has none).
    torques = (
        turn.sense
        * np.cross(
            np.c_[turn.points, np.zeros(2)], np.c_[turn.inward, np.zeros(2)]
        )[:, 2]
    )
    assert np.all(torques >= 0.0) and np.any(torques > 0.0)


def test_the_planner_turns_first_when_one_push_cannot_park():
    bench = Bench()
    corners, _ = bench.corners(pose=POSE)
    move = _plan(bench, corners, may_turn=True)
    assert isinstance(move, Move) and move.turn is not None
    # Right after a turn no second turn is planned.
    assert _plan(bench, corners, may_turn=False).turn is None


def test_a_box_at_its_goal_is_turned_to_the_goal_heading():
    bench = Bench()
    goal = bench.scenario.box.goal
    pose = (goal[0], goal[1], goal[2] + 25.0)
    corners, _ = bench.corners(pose=pose)
    move = _plan(bench, corners, may_turn=True)
    assert isinstance(move, Move) and move.turn is not None
    # The exact turn, not the 15 deg grid's (perspective: within 1 deg).
    assert math.degrees(move.turn.angle) == pytest.approx(25.0, abs=1.0)
    assert move.prediction[0] > 0.5


# 0.34 m from the default goal and 80 deg off: no turn of the grid is
# followed by a push predicted to park the box.
FAR = (0.45, 0.2, 10.0)


def test_when_no_turn_parks_the_one_that_ends_nearest_is_taken():
    """As many moves as it takes: the turn after which a push is
    predicted to end nearest the goal, and nearer than a push from here;
    the plan on the turned box's image predicts the same."""
    bench, size, corners, H_IO, found = _search(FAR)
    assert found is not None
    turn, push, verdict = found
    assert verdict[0] < 0.5  # no turn parks it

    def error(v):
        return v[1] + 0.1 * math.radians(abs(v[2]))

    direct = _plan(bench, corners, may_turn=False)
    if isinstance(direct, Move):
        assert error(verdict) < error(direct.prediction)
    after = turned_corners(H_IO=H_IO, size=size, angle=turn.sense * turn.angle)
    again = _plan(bench, after, may_turn=False)
    assert isinstance(again, Move)
    np.testing.assert_allclose(again.prediction[1:3], verdict[1:3])
    # And plan takes that turn.
    planned = _plan(bench, corners, may_turn=True)
    assert isinstance(planned, Move) and planned.turn is not None
    assert planned.turn.angle == pytest.approx(turn.angle)


def test_the_nearest_ending_turn_is_one_the_arms_can_make():
    """When the arms cannot make the turn that would end nearest (here a
    reach test that refuses its contacts), the search takes the nearest
    of the turns they can make, not none (wide seed 1005 was refused at
    once so)."""
    pose = (0.6, 0.2, 60.0)  # no turn parks it; three leave a push
    bench, size, corners, H_IO, found = _search(pose)
    best, _, verdict = found
    assert verdict[0] < 0.5
    angle = best.sense * best.angle
    refused = [
        object_to_image(H_IO=H_IO, p=rotated_point(p_obj=p, angle=angle))
        for p in best.points
    ]

    def within_reach(arm, uv):
        uv = np.atleast_2d(uv)
        return not np.any(np.linalg.norm(uv - refused[arm], axis=1) < 1e-6)

    rules = _rules(bench)
    dut = search_turn(
        H_IO=H_IO,
        target_corners=bench.models.target_corners,
        p_arms=bench.frame(t=0.0, pose=pose).markers,
        size=size,
        config=bench.setup.config,
        rules=rules,
        within_reach=within_reach,
    )
    assert dut is not None
    turn, _, other = dut
    assert turn.sense * turn.angle != pytest.approx(angle)
    error = predicted_error
    assert error(position_error=other[1], yaw_error_deg=other[2]) >= error(
        position_error=verdict[1], yaw_error_deg=verdict[2]
    )
