"""No move that makes no progress (issue 14: "until parked or no move
makes progress"): a move not predicted to park the box is made only when
it is predicted to end nearer the goal than the box stands. On exact
images of the default scene, without a simulation."""

import dataclasses as dc
import math

import numpy as np
import pytest
from park_test_helpers import START, Bench, into_push, plan_at

from push_servo.park.approach import (
    MAX_TURNS_IN_A_ROW,
    retreat_step,
    wait_step,
)
from push_servo.park.goal_position import goal_offset_m, within_tolerance
from push_servo.park.phases import Outcome, Phase, initial_state
from push_servo.park.planner import NO_PROGRESS, Move, Refused
from push_servo.park.progress import MIN_PROGRESS_M, makes_progress
from push_servo.pushing.box_rotation import heading_error
from push_servo.pushing.push_prediction import predicted_error

# The default goal (0.74, 0, 90).
GOAL = (0.74, 0.0, 90.0)
# Shipped seed 6772 after its first push (ground truth): 8.2 mm beside
# its goal, the heading 0.4 deg off.
BESIDE = (0.7406, -0.0082, 89.6)


def test_a_move_must_be_predicted_to_end_nearer_by_the_least_progress():
    """8 mm off with the heading 1 deg off: a rollout that ends 1 mm
    nearer in ``predicted_error`` (less a micrometre) is no progress, one
    that ends nearer still is. A verdict that converges, or a push with
    no rollout (NaN), is not judged."""
    offset, heading = 0.008, math.radians(1.0)
    now = predicted_error(position_error=offset, yaw_error_deg=1.0)
    edge = now - MIN_PROGRESS_M  # The predicted error to beat.
    assert not makes_progress(
        prediction=np.array([0, edge + 1e-6, 0, 40]),
        offset_m=offset,
        heading=heading,
    )
    assert makes_progress(
        prediction=np.array([0, edge - 1e-6, 0, 40]),
        offset_m=offset,
        heading=heading,
    )
    for verdict in ([1, offset, 1.0, 20], [math.nan] * 4):
        assert makes_progress(
            prediction=np.array(verdict), offset_m=offset, heading=heading
        )


def test_beside_the_goal_the_push_that_cannot_take_the_offset_is_refused():
    """8 mm beside the goal with the heading right (no turn allowed now),
    P1's forward-only law cannot take the offset out: the push is refused
    as no progress (seed 6772 made it and ended 11.8 mm off). 4 cm short
    of the goal on the same line a push is planned, predicted to park."""
    move, _, _ = plan_at(BESIDE, may_turn=False)
    assert isinstance(move, Refused) and move.reason == NO_PROGRESS
    short = (GOAL[0] - 0.04, BESIDE[1], BESIDE[2])
    move, _, _ = plan_at(short, may_turn=False)
    assert isinstance(move, Move) and move.prediction[0] > 0.5


def _wait_after_turns(pose):
    """WAIT with as many turns in a row as allowed behind it."""
    bench = Bench()
    frame = bench.frame(t=0.0, pose=pose)
    state = dc.replace(
        initial_state(),
        moves=3,
        turned=True,
        turns_in_a_row=MAX_TURNS_IN_A_ROW,
    )
    state, phase = wait_step(frame, state, bench.setup)
    size = bench.size[:2]
    heading = heading_error(
        corners=frame.corners_left,
        target_corners=bench.models.target_corners,
        size=size,
    )
    near = within_tolerance(
        H_IO=frame.H_IO,
        target_corners=bench.models.target_corners,
        heading=heading,
    )
    offset = goal_offset_m(
        H_IO=frame.H_IO, target_corners=bench.models.target_corners
    )
    return state, phase, near, offset


@pytest.mark.parametrize(
    "pose, parked",
    [(BESIDE, True), ((GOAL[0], GOAL[1] - 0.015, GOAL[2]), False)],
)
def test_with_no_move_making_progress_the_episode_ends_named(pose, parked):
    """With no move predicted to make progress, the supervisor ends the
    episode at once: DONE (``NEAREST``) when the image puts the box
    within the task's tolerance (8.2 mm), FAILED (``NO_PROGRESS``) when
    not (15 mm beside the goal)."""
    state, phase, near, offset = _wait_after_turns(pose)
    assert near == parked
    assert offset == pytest.approx(
        math.hypot(*np.subtract(pose, GOAL)[:2]), abs=5e-4
    )
    if parked:
        assert (phase, state.outcome) == (Phase.DONE, Outcome.NEAREST)
    else:
        assert (phase, state.outcome) == (Phase.FAILED, Outcome.NO_PROGRESS)


@pytest.mark.parametrize("pose, parked", [(BESIDE, True), (START, False)])
def test_a_stall_with_the_box_within_tolerance_ends_parked(pose, parked):
    """A push that stalled without progress, back from the faces: with
    the box 8.2 mm beside its goal in the image the episode ends DONE
    (``NEAREST``; fresh shipped seeds 6801-6850 ended three such
    episodes FAILED, 4-8 mm off), at the start's 0.22 m FAILED
    (``PUSH_STALLED``)."""
    bench = Bench()
    state = into_push(bench)
    state = dc.replace(state.copy(), phase=Phase.RETREAT, stalled=True)
    state.best_rho, state.best_phi = state.move_rho, state.move_phi
    for arm in state.arms:
        arm.t0, arm.T = 0.0, 0.0  # back from the faces
    frame = bench.frame(t=state.t_last + 0.04, pose=pose)
    state, phase = retreat_step(frame, state, bench.setup)
    if parked:
        assert (phase, state.outcome) == (Phase.DONE, Outcome.NEAREST)
    else:
        assert (phase, state.outcome) == (Phase.FAILED, Outcome.PUSH_STALLED)
