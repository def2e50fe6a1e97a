"""The arms back out of the view of a box they hide (``park.view``), on
synthetic frames."""

import dataclasses as dc

import numpy as np
import pytest
from park_test_helpers import (
    HIDDEN,
    HOME_MARKERS_W,
    Bench,
    camera_move_in_above,
    into_push,
    step_frame,
    step_until,
)

from push_servo.park.phases import Outcome, Phase, initial_state
from push_servo.park.view import VIEW_WAIT_S


def _hidden_for(bench, state, *, seconds, **hide):
    """Steps ``seconds`` of frames that hide the box (``hide``: the frame's
    changes), the markers seen; returns the states, one per frame."""
    states, t = [], state.t_last
    for _ in range(round(seconds / bench.setup.period)):
        t += bench.setup.period
        state = step_frame(bench, state, t=t, **hide)
        states.append(state)
    return states


def test_a_push_hidden_by_the_arms_backs_off_and_plans_again():
    """The box hidden in the left image in PUSH while both markers are
    seen: the arms hold for VIEW_WAIT_S, then back off the faces (from
    the corners last seen) and plan again once back."""
    bench = Bench()
    state = into_push(bench)
    hide = dict(HIDDEN, box_valid=(False, True))
    states = _hidden_for(bench, state, seconds=VIEW_WAIT_S + 0.2, **hide)
    phases = [s.phase for s in states]
    waited = phases.index(Phase.RETREAT) * bench.setup.period
    assert VIEW_WAIT_S - 0.05 < waited < VIEW_WAIT_S + 0.1
    assert all(p == Phase.PUSH for p in phases[: phases.index(Phase.RETREAT)])
    backing = states[-1]
    assert backing.replan and not backing.turning
    for arm in backing.arms:
        assert np.all(np.isfinite(arm.p1))
        # Straight back from the face at push height: 2-12 cm away.
        assert 0.02 < np.linalg.norm(arm.p1 - arm.p0) < 0.12
    back, visited = step_until(
        bench, backing, lambda s: s.phase == Phase.WAIT, t_max=40.0, **hide
    )
    assert visited[-1] == Phase.WAIT


def _wait_after_a_move(bench):
    """The state in WAIT after the first turn or push (markers where the
    retreat left them)."""
    state = into_push(bench)
    state = dc.replace(state, phase=Phase.WAIT)
    return state


def test_a_plan_hidden_by_the_arms_goes_back_to_where_the_box_was_seen():
    """WAIT after a move with the box hidden by the arms: the markers go
    straight back to where the last plan saw the box from (the home
    markers, here), then WAIT; still hidden there, the watchdog ends it
    (features lost) without another retreat."""
    bench = Bench()
    state = _wait_after_a_move(bench)
    t = state.t_last + bench.setup.period
    after = step_frame(bench, state, t=t, **HIDDEN)
    assert after.phase == Phase.RETREAT and after.replan
    home = bench.to_Cl(HOME_MARKERS_W)
    for arm, p in zip(after.arms, home, strict=True):
        np.testing.assert_allclose(arm.p1, p, atol=1e-9)
    back, visited = step_until(
        bench,
        after,
        lambda s: s.phase in (Phase.DONE, Phase.FAILED),
        t_max=t + 30.0,
        **HIDDEN,
    )
    assert visited == [Phase.RETREAT, Phase.WAIT, Phase.FAILED]
    assert back.outcome == Outcome.FEATURES_LOST
    # Seen again on the way: a plan at once (LIFT or ABOVE), not a loss.
    seen, visited = step_until(
        bench,
        after,
        lambda s: s.phase not in (Phase.RETREAT, Phase.WAIT),
        t_max=t + 30.0,
    )
    assert visited == [Phase.RETREAT, Phase.WAIT, seen.phase]
    assert seen.phase in (Phase.LIFT, Phase.ABOVE)
    assert seen.t_last - after.t_last < 3.5 * bench.setup.period


def test_a_camera_move_carries_where_the_box_was_seen_into_the_new_view():
    """A head move (6 deg, 3 cm) in ABOVE: the points the plan saw the box
    from (the home markers) follow into the new view, to within what the
    head's turn does to their offset from the markers (2 sin 3 deg of
    it) and what the markers moved in the frame before (6 mm at most at
    the approach speed)."""
    state, moved, _, after = camera_move_in_above(Bench(), at=1.5)
    assert after.camera_moves == 1
    home_new = moved.to_Cl(HOME_MARKERS_W)
    for arm, before, p in zip(after.arms, state.arms, home_new, strict=True):
        offset = np.linalg.norm(before.view_p - before.seen_p)
        assert offset > 0.05  # the arms have moved off home
        error = np.linalg.norm(arm.view_p - p)
        assert error < 2.0 * np.sin(np.radians(3.0)) * offset + 0.006
        # Uncarried, the old point would be off by the head's move.
        assert np.linalg.norm(before.view_p - p) > 2.0 * error


def test_a_marker_hidden_in_a_push_backs_off_on_the_arms_motion():
    """A marker no image sees (predicted: valid, not seen) while the box
    is seen, in PUSH: after VIEW_WAIT_S the fingertips back off and the
    supervisor plans again (wide seeds 1008 and 1016 held until
    features-lost)."""
    bench = Bench()
    state = into_push(bench)
    hide = dict(markers_seen=(True, False))
    states = _hidden_for(bench, state, seconds=VIEW_WAIT_S + 0.2, **hide)
    phases = [s.phase for s in states]
    waited = phases.index(Phase.RETREAT) * bench.setup.period
    assert VIEW_WAIT_S - 0.05 < waited < VIEW_WAIT_S + 0.1
    assert states[-1].replan


@pytest.mark.parametrize(
    "hide",
    [
        dict(HIDDEN, markers_valid=(True, False)),  # a marker lost too
        dict(HIDDEN, markers_seen=(False, False)),  # a panel, predicted
    ],
)
def test_not_hidden_by_the_arms_they_hold_until_the_watchdog(hide):
    """Not hidden by the arms (a marker lost too, or nothing seen, the
    markers only predicted: a panel over everything): no retreat, the arms
    hold (P2 sec. V) until the features-lost watchdog ends the episode."""
    bench = Bench()
    state = into_push(bench)
    config = bench.setup.config
    states = _hidden_for(
        bench, state, seconds=config.features_lost_timeout + 0.2, **hide
    )
    assert Phase.RETREAT not in [s.phase for s in states]
    assert not any(s.enabled for s in states[:-1])
    assert states[-1].phase == Phase.FAILED
    assert states[-1].outcome == Outcome.FEATURES_LOST


def test_the_box_and_a_marker_hidden_in_a_turn_back_off_too():
    """The box and one marker hidden at once in TURN (an arm over both,
    wide seed 1005 after its re-plan), the other marker seen: back off
    after VIEW_WAIT_S and plan again."""
    bench = Bench()
    state, _ = step_until(
        bench,
        initial_state(),
        lambda s: s.phase == Phase.TURN,
        t_max=30.0,
        pose=(0.625, 0.021, 117.1),  # a box that must turn first
    )
    assert state.phase == Phase.TURN
    hide = dict(HIDDEN, markers_seen=(True, False))
    states = _hidden_for(
        bench,
        state,
        seconds=VIEW_WAIT_S + 0.2,
        pose=(0.625, 0.021, 117.1),
        **hide,
    )
    phases = [s.phase for s in states]
    assert Phase.RETREAT in phases
    waited = phases.index(Phase.RETREAT) * bench.setup.period
    assert VIEW_WAIT_S - 0.05 < waited < VIEW_WAIT_S + 0.1
    assert states[-1].replan and not states[-1].turning
