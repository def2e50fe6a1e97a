"""The approach goes on from where the box was last seen while an arm
hides it (``steps.box_as_last_seen``): in every phase in which nothing
touches the box (LIFT, ABOVE, DOWN, CONTACT), not while the arms hold it
(TURN, PUSH), where the box moves."""

import dataclasses as dc

import numpy as np
import pytest
from park_test_helpers import Bench

from push_servo.park.phases import Phase, initial_state
from push_servo.park.steps import box_as_last_seen

POSE = (0.62, 0.0, 80.0)


@pytest.fixture(scope="module")
def bench():
    return Bench()


def _state_and_hidden_frame(bench, phase):
    seen = bench.frame(t=1.0, pose=POSE)
    state = initial_state()
    state.phase = phase
    state.seen_corners = seen.corners_left.copy()
    state.seen_corners_right = seen.corners_right.copy()
    state.seen_transfer = np.eye(3)
    # The box hidden in both images, the markers seen.
    hidden = dc.replace(
        bench.frame(t=1.04, pose=POSE),
        corners_left=np.full((4, 2), np.nan),
        corners_right=np.full((4, 2), np.nan),
        box_valid=(False, False),
    )
    return seen, state, hidden


@pytest.mark.parametrize(
    "phase", [Phase.LIFT, Phase.ABOVE, Phase.DOWN, Phase.CONTACT]
)
def test_nothing_touches_the_box_so_it_is_where_it_was_seen(bench, phase):
    seen, state, hidden = _state_and_hidden_frame(bench, phase)
    frame = box_as_last_seen(hidden, state)
    assert frame.box_valid == (True, True)
    np.testing.assert_array_equal(frame.corners_left, seen.corners_left)
    np.testing.assert_array_equal(frame.corners_right, seen.corners_right)


@pytest.mark.parametrize("phase", [Phase.TURN, Phase.PUSH, Phase.WAIT])
def test_not_while_the_box_may_move_or_for_a_plan(bench, phase):
    _, state, hidden = _state_and_hidden_frame(bench, phase)
    assert box_as_last_seen(hidden, state) is hidden


def test_not_without_the_markers(bench):
    _, state, hidden = _state_and_hidden_frame(bench, Phase.ABOVE)
    hidden = dc.replace(hidden, markers_valid=(True, False))
    assert box_as_last_seen(hidden, state) is hidden
