"""On the way between contacts, the arm that closes in on the other waits
(``park.give_way``), on the default episode's first move over the box."""

import numpy as np
from park_test_helpers import Bench, step_frame, step_until

from push_servo.control.arm_clearance import STOP
from push_servo.park.give_way import moving
from push_servo.park.motion import desired_point
from push_servo.park.phases import Outcome, Phase, initial_state


def _in_above(bench):
    """The state a few frames into the first ABOVE, both arms moving."""
    state, _ = step_until(
        bench,
        initial_state(),
        lambda s: s.phase == Phase.ABOVE and s.clock > 0.5,
        t_max=10.0,
    )
    assert state.phase == Phase.ABOVE
    assert moving(state, 0) and moving(state, 1)
    return state


def _step(bench, state, **frame_kw):
    return step_frame(
        bench, state, t=state.t_last + bench.setup.period, **frame_kw
    )


def test_the_arm_that_closes_in_waits_for_the_other():
    bench = Bench()
    state = _in_above(bench)
    ends = [arm.p1.copy() for arm in state.arms]
    right_end = state.arms[1].t0 + state.arms[1].T
    t = state.t_last + bench.setup.period
    here = desired_point(state=state, arm=state.arms[0], t=t)[0]
    after = _step(bench, state, clearance=0.04, closing=(0.3, 0.0))
    assert after.phase == Phase.ABOVE and after.giving_way == 0
    # The left arm stands where its desired point was and goes on to the
    # same end once the right arm's segment has ended; the right goes on.
    left, right = after.arms
    np.testing.assert_allclose(left.p0, here, atol=1e-12)
    np.testing.assert_array_equal(left.p1, ends[0])
    assert left.t0 == right_end
    assert not moving(after, 0) and moving(after, 1)
    np.testing.assert_array_equal(right.p1, ends[1])
    assert right.t0 + right.T == right_end
    # It stays there while the right arm moves on.
    later = _step(bench, after, clearance=0.03, closing=(0.02, -0.1))
    np.testing.assert_allclose(
        desired_point(state=later, arm=later.arms[0], t=later.t_last)[0],
        here,
        atol=1e-12,
    )
    assert later.phase == Phase.ABOVE


def test_arms_that_still_close_in_stop_before_they_meet():
    """After the left arm gave way, the right one closes in too: both hold
    where they are and the episode ends, named."""
    bench = Bench()
    state = _step(bench, _in_above(bench), clearance=0.04, closing=(0.3, 0.0))
    assert state.giving_way == 0
    after = _step(bench, state, clearance=0.025, closing=(0.0, 0.25))
    assert after.phase == Phase.FAILED
    assert after.outcome == Outcome.ARMS_BLOCKED
    for arm in after.arms:
        np.testing.assert_array_equal(arm.p0, arm.p1)


def test_near_arms_that_do_not_close_in_go_on():
    bench = Bench()
    state = _in_above(bench)
    for kw in (
        dict(clearance=0.5 * STOP, closing=(-0.2, 0.01)),  # drawing apart
        dict(clearance=0.06, closing=(0.1, 0.0)),  # not near soon
    ):
        after = _step(bench, state, **kw)
        assert after.phase == Phase.ABOVE and after.giving_way == -1
        for a, b in zip(after.arms, state.arms, strict=True):
            assert (a.t0, a.T) == (b.t0, b.T)


def test_the_arms_give_way_afresh_in_the_next_phase():
    """The wait ends with the phase: the left arm's segment, started when
    the right's ended, takes the phase on to DOWN, where either arm may
    give way again."""
    bench = Bench()
    state = _step(bench, _in_above(bench), clearance=0.04, closing=(0.3, 0.0))
    state, visited = step_until(
        bench, state, lambda s: s.phase == Phase.DOWN, t_max=20.0
    )
    assert visited[-1] == Phase.DOWN and Phase.FAILED not in visited
    assert state.giving_way == -1
