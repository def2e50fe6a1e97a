"""Re-planning (issue 14): after a stalled push that made progress, after
a move of the camera, and the approach going on while an arm hides the
box. On synthetic frames, without a simulation."""

import dataclasses as dc

import numpy as np
import pytest
from park_test_helpers import (
    HIDDEN,
    START,
    Bench,
    camera_move_in_above,
    camera_move_in_push,
    into_push,
    moved_bench,
    step_frame,
    step_until,
)

from push_servo.park.approach import wait_step
from push_servo.park.camera_move import camera_jumped, explained_by_zoom
from push_servo.park.phases import Outcome, Phase, initial_state
from push_servo.park.progress import made_progress
from push_servo.park.steps import advance


def test_the_plan_remembers_the_image_errors_it_started_from():
    bench = Bench()
    state = step_frame(bench, initial_state(), t=0.04)
    assert state.phase == Phase.ABOVE
    # The default start is ~0.22 m from the goal: tens of pixels.
    assert 20.0 < state.move_rho < 200.0
    assert 0.0 <= state.move_phi < np.radians(10.0)


def test_a_stalled_push_that_made_progress_plans_again():
    bench = Bench()
    state = into_push(bench)
    rho0 = state.move_rho
    t_push = state.t_last

    def polar(s, t):
        # rho falls by 20 px over 2 s, then stays: the push stalls.
        rho = rho0 - 10.0 * min(t - t_push, 2.0)
        return [rho, 0.0, 0.05]

    state, visited = step_until(
        bench,
        state,
        lambda s: s.phase in (Phase.LIFT, Phase.ABOVE, Phase.FAILED),
        t_max=t_push + 30.0,
        polar=polar,
    )
    assert visited[:4] == [Phase.PUSH, Phase.RETREAT, Phase.WAIT, Phase.LIFT]
    assert state.moves == 2 and state.pushes == 2


def test_a_box_hidden_at_the_retreats_end_is_left_to_wait():
    """A stalled push that made progress, the box not in the frame when
    the retreat ends (shipped seed 6758 ended "stalled" 111 mm off so):
    WAIT, which plans from the first frame that shows the box, not
    FAILED."""
    bench = Bench()
    state = into_push(bench)
    rho0 = state.move_rho
    t_push = state.t_last

    def polar(s, t):
        if s.phase == Phase.RETREAT:
            return [np.nan] * 3  # An arm hides the box.
        return [rho0 - 10.0 * min(t - t_push, 2.0), 0.0, 0.05]

    state, visited = step_until(
        bench,
        state,
        lambda s: s.phase in (Phase.WAIT, Phase.FAILED),
        t_max=t_push + 30.0,
        polar=polar,
    )
    assert visited == [Phase.PUSH, Phase.RETREAT, Phase.WAIT]


def test_a_stalled_push_without_progress_still_fails():
    bench = Bench()
    state = into_push(bench)
    stuck = [state.move_rho + 1.0, 0.0, state.move_phi + 0.01]
    state, visited = step_until(
        bench,
        state,
        lambda s: s.phase in (Phase.WAIT, Phase.FAILED),
        t_max=state.t_last + 30.0,
        polar=lambda s, t: stuck,
    )
    assert visited == [Phase.PUSH, Phase.RETREAT, Phase.FAILED]
    assert state.outcome == Outcome.PUSH_STALLED


def test_the_planner_takes_the_arms_sides_from_their_home():
    """After a turn the markers stand on opposite faces of the box, their
    mean on the box (wide seed 1015 was refused every push so): the plan
    takes the arms' sides from where the markers stood at the first plan,
    and plans the push it planned from home. Taken from the markers where
    they stand, the same image plans another turn."""
    bench = Bench()
    home = bench.frame(t=0.0, pose=START)
    first, _ = wait_step(home, initial_state(), bench.setup)
    np.testing.assert_allclose(first.home_markers, home.markers)
    x, y = START[:2]
    beside = np.array([[x, y + 0.25, 0.15], [x, y - 0.25, 0.15]])
    frame = bench.frame(t=0.04, pose=START, markers_W=beside)
    after = dc.replace(
        first.copy(), phase=Phase.WAIT, turned=True, turns_in_a_row=1
    )
    state, phase = wait_step(frame, after, bench.setup)
    assert phase == Phase.LIFT and not state.turning
    np.testing.assert_allclose(state.plan, first.plan)
    unknown = dc.replace(after.copy(), home_markers=np.full((2, 2), np.nan))
    state, _ = wait_step(frame, unknown, bench.setup)
    assert state.turning


def test_progress_is_measured_against_the_plan():
    state = initial_state()
    state.move_rho, state.move_phi = 50.0, 0.2
    state.best_rho, state.best_phi = 46.0, 0.19
    assert not made_progress(state)
    state.best_rho = 44.0
    assert made_progress(state)
    state.best_rho, state.best_phi = 50.0, 0.2 - np.radians(2.5)
    assert made_progress(state)


def test_the_approach_goes_on_over_a_hidden_box():
    """Over the box (ABOVE) nothing touches it either: the move goes on
    from where it was last seen (wide seed 1001 held there until the
    features were lost)."""
    bench = Bench()
    state, _ = step_until(
        bench, initial_state(), lambda s: s.phase == Phase.ABOVE, t_max=5.0
    )
    t = state.t_last + bench.setup.period
    later = step_frame(bench, state, t=t, **HIDDEN)
    assert later.phase == Phase.ABOVE and later.enabled


def test_the_approach_goes_on_while_an_arm_hides_the_box():
    bench = Bench()
    state, _ = step_until(
        bench, initial_state(), lambda s: s.phase == Phase.DOWN, t_max=10.0
    )
    state, visited = step_until(
        bench,
        state,
        lambda s: s.phase in (Phase.PUSH, Phase.FAILED),
        t_max=state.t_last + 20.0,
        **HIDDEN,
    )
    # The box is needed again only once the push starts (it is not
    # touched before): down and to contact, the approach moves from where
    # it was last seen, and the features count as seen.
    assert visited == [Phase.DOWN, Phase.CONTACT, Phase.PUSH]
    assert state.enabled
    # In the push the box must be seen: the arms hold.
    t = state.t_last + bench.setup.period
    held = step_frame(bench, state, t=t, **HIDDEN)
    assert not held.enabled and held.phase == Phase.PUSH


def test_the_box_in_the_left_image_is_enough_to_push():
    bench = Bench()
    state = into_push(bench)
    t = state.t_last + bench.setup.period
    frame_kw = dict(box_valid=(True, False))
    later = step_frame(bench, state, t=t, **frame_kw)
    assert later.enabled and later.phase == Phase.PUSH
    # Before the first plan both images are needed (the top plane).
    waiting = step_frame(bench, initial_state(), t=0.04, **frame_kw)
    assert waiting.phase == Phase.WAIT and not waiting.enabled


def test_a_camera_move_without_fiducials_ends_camera_moved():
    bench = Bench()
    state, _, frame = camera_move_in_push(bench)
    assert camera_jumped(
        corners_then=np.vstack([state.seen_corners, state.seen_markers]),
        corners_now=np.vstack([frame.corners_left, frame.markers]),
    )
    after = advance(frame, state, bench.setup)
    assert after.phase == Phase.FAILED
    assert after.outcome == Outcome.CAMERA_MOVED
    assert after.camera_moves == 1
    # The arms hold where their markers are seen now.
    for p, arm in zip(frame.p_ClT, after.arms, strict=True):
        np.testing.assert_allclose(arm.p1, p)
        np.testing.assert_allclose(arm.p0, p)


def test_a_camera_move_with_fiducials_backs_off_and_plans_again():
    state, moved, frame = camera_move_in_push(Bench())
    t = frame.t
    # A transfer (fiducials seen) that is no zoom: the jump is a move.
    after = advance(dc.replace(frame, transfer=np.eye(3)), state, moved.setup)
    assert after.phase == Phase.RETREAT and after.replan
    assert after.camera_moves == 1
    # The retreat starts where the markers are seen in the new view.
    for p, arm in zip(frame.p_ClT, after.arms, strict=True):
        np.testing.assert_allclose(arm.p0, p)
    state, visited = step_until(
        moved,
        after,
        lambda s: s.phase in (Phase.LIFT, Phase.ABOVE, Phase.FAILED),
        t_max=t + 10.0,
        transfer=np.eye(3),
    )
    assert visited == [Phase.RETREAT, Phase.WAIT, Phase.LIFT]
    assert not state.replan


def test_a_camera_move_with_the_fiducials_unseen_ends_goal_lost():
    """The head moved and a fiducial left the view (wide seed 1007): the
    transfer is the old view's, so no plan is made from it; the arms hold
    after backing off, and the episode ends "goal lost" once the features
    timeout has passed. Measured in the new view, the same retreat plans
    again (the test above)."""
    state, moved, frame = camera_move_in_push(Bench())
    t = frame.t
    stale = dict(transfer=np.eye(3), transfer_fresh=False)
    after = advance(dc.replace(frame, **stale), state, moved.setup)
    assert after.phase == Phase.RETREAT and after.goal_stale
    timeout = moved.setup.config.features_lost_timeout
    state, visited = step_until(
        moved,
        after,
        lambda s: s.phase in (Phase.LIFT, Phase.ABOVE, Phase.FAILED),
        t_max=t + 3.0 * timeout,
        **stale,
    )
    assert visited == [Phase.RETREAT, Phase.WAIT, Phase.FAILED]
    assert state.outcome == Outcome.GOAL_LOST
    waited = state.t_last - t
    assert timeout < waited < timeout + 3.0  # the retreat, then the wait


def test_a_camera_move_while_an_arm_hides_the_box_is_seen():
    """In ABOVE an arm hides the box (in both images) as the head moves:
    the markers alone show the jump (wide seed 1005 drove its arms at the
    stale waypoints into the box), with and without fiducials. Without
    the move, the same hidden frames go on in ABOVE."""
    bench = Bench()
    state = step_frame(bench, initial_state(), t=0.04)
    state, _ = step_until(bench, state, lambda s: s.clock > 1.0, t_max=5.0)
    assert state.phase == Phase.ABOVE
    t = state.t_last + bench.setup.period
    hidden = step_frame(bench, state, t=t, **HIDDEN)
    assert hidden.phase == Phase.ABOVE and hidden.enabled
    moved = moved_bench()
    t += bench.setup.period
    markers = bench.tracked_markers_W(state=hidden, t=t)
    frame = dc.replace(
        moved.frame(t=t, pose=START, markers_W=markers), **HIDDEN
    )
    after = advance(frame, hidden, bench.setup)
    assert after.phase == Phase.FAILED
    assert after.outcome == Outcome.CAMERA_MOVED
    with_fiducials = advance(
        dc.replace(frame, transfer=np.eye(3)), hidden, bench.setup
    )
    assert with_fiducials.phase == Phase.WAIT
    assert with_fiducials.camera_moves == 1
    still = dc.replace(
        bench.frame(t=t, pose=START, markers_W=markers), **HIDDEN
    )
    assert advance(still, hidden, bench.setup).phase == Phase.ABOVE


def test_a_zoom_is_not_a_camera_move():
    rng = np.random.default_rng(3)
    then = rng.uniform(100, 500, (4, 2))
    centre = np.array([320.0, 240.0])
    now = centre + 1.3 * (then - centre)
    assert camera_jumped(corners_then=then, corners_now=now)
    assert explained_by_zoom(
        corners_then=then, corners_now=now, scale=1.3, centre=centre
    )
    shifted = now + [30.0, 0.0]
    assert not explained_by_zoom(
        corners_then=then, corners_now=shifted, scale=1.3, centre=centre
    )
    # The box moving a few pixels is not a jump.
    assert not camera_jumped(corners_then=then, corners_now=then + 3.0)


def test_a_knocked_box_is_not_a_camera_move():
    bench = Bench()
    state = into_push(bench)
    t = state.t_last + bench.setup.period
    knocked = (START[0] + 0.1, START[1] + 0.05, START[2] + 10.0)
    after = step_frame(bench, state, t=t, pose=knocked)
    assert after.camera_moves == 0 and after.phase == Phase.PUSH


def test_the_retreat_needs_only_the_markers():
    bench = Bench()
    state = into_push(bench)
    state, visited = step_until(
        bench,
        state,
        lambda s: s.phase == Phase.RETREAT,
        t_max=state.t_last + 10.0,
        polar=lambda s, t: [0.5, 0.0, 0.0],  # parked in the image
    )
    assert state.phase == Phase.RETREAT
    state, visited = step_until(
        bench,
        state,
        lambda s: s.phase in (Phase.DONE, Phase.FAILED),
        t_max=state.t_last + 10.0,
        **HIDDEN,
    )
    assert visited == [Phase.RETREAT, Phase.DONE]
    assert state.outcome == Outcome.PARKED


GOAL = (0.74, 0.0, 90.0)  # the default goal


def _stall_near_the_goal(*, pose):
    """The phases of a push that made progress and stalls at 5 px and
    0.5 deg (the law's last part) with the box at ``pose``."""
    bench = Bench()
    state = into_push(bench)
    return step_until(
        bench,
        state,
        lambda s: s.phase in (Phase.WAIT, Phase.FAILED),
        t_max=state.t_last + 30.0,
        pose=pose,
        polar=lambda s, t: [5.0, 0.0, np.radians(0.5)],
    )


def test_a_push_stalled_at_the_goal_position_is_not_redone():
    # What is left (5 px, 0.5 deg, 3 mm from the goal's position) is the
    # law's last part: a new approach would end no nearer. It is within
    # the task's tolerance in the image: DONE, not FAILED.
    state, visited = _stall_near_the_goal(
        pose=(GOAL[0] + 0.003, GOAL[1], GOAL[2] + 0.5)
    )
    assert visited == [Phase.PUSH, Phase.RETREAT, Phase.DONE]
    assert state.outcome == Outcome.NEAREST


def test_a_push_stalled_beside_the_goal_plans_again():
    # The same 5 px with the box 15 mm beside its goal (shipped seed 6453,
    # a wide lens): pixels say nothing of metres, so another move.
    state, visited = _stall_near_the_goal(
        pose=(GOAL[0], GOAL[1] + 0.015, GOAL[2] + 0.5)
    )
    assert visited == [Phase.PUSH, Phase.RETREAT, Phase.WAIT]


def test_the_box_hidden_in_one_image_while_turning_is_no_camera_move():
    # The right image loses the box while the left still shows it and the
    # arms go on; when the right sees it again, the box has moved on, and
    # that is no jump: the comparison is with the last left frame.
    bench = Bench()
    state = into_push(bench)
    t = state.t_last
    pose = np.array(START, float)
    for k in range(40):  # 1.6 s, the box carried 8 cm and turned 8 deg
        t += bench.setup.period
        pose += [0.0, 0.002, 0.2]
        right_hidden = k < 39
        frame = bench.frame(
            t=t,
            pose=tuple(pose),
            plan=state.plan,
            markers_W=bench.tracked_markers_W(state=state, t=t)
            + [0.0, 0.002 * (k + 1), 0.0],
        )
        if right_hidden:
            frame = dc.replace(frame, box_valid=(True, False))
        state = advance(frame, state, bench.setup)
    assert state.camera_moves == 0


def test_a_camera_move_over_the_box_holds_and_plans_again():
    _, _, frame, after = camera_move_in_above(Bench(), at=0.6)
    # No retreat down to push height: hold where seen, then a new plan.
    assert after.phase == Phase.WAIT and after.camera_moves == 1
    for p, arm in zip(frame.p_ClT, after.arms, strict=True):
        np.testing.assert_allclose(arm.p0, p)
        np.testing.assert_allclose(arm.p1, p)


def test_only_a_zoom_is_followed():
    """The stored points are re-scaled for a zoom's transfer, not for the
    table plane's homography of a moved head with the same scale (its
    scale jittered with the fiducials' noise and moved the desired points
    by centimetres each frame)."""
    bench = Bench()
    state = into_push(bench)
    t = state.t_last + bench.setup.period
    s = 1.01
    zoom = np.array([[s, 0.0, 320.0 * (1 - s)], [0.0, s, 0.0], [0, 0, 1.0]])
    plane = zoom.copy()
    plane[0, 1], plane[2, 0] = 1e-3, 1e-7
    plane[:2, :2] *= s / np.sqrt(np.linalg.det(plane[:2, :2]))
    moved = {}
    for name, H in (("zoom", zoom), ("plane", plane)):
        frame = dc.replace(
            bench.frame(
                t=t,
                pose=START,
                plan=state.plan,
                markers_W=bench.tracked_markers_W(state=state, t=t),
            ),
            transfer=H,
        )
        assert frame.zoom == pytest.approx(s, rel=1e-9)
        after = advance(frame, state, bench.setup)
        moved[name] = np.linalg.norm(after.plane_d - state.plane_d)
    assert moved["zoom"] > 1e-3
    assert moved["plane"] == 0.0
