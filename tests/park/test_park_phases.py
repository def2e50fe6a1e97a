"""The supervisor's phases on synthetic frames, without a simulation."""

import dataclasses as dc
import functools
import math

import numpy as np
import pytest
from park_test_helpers import HOME_MARKERS_W, Bench

from push_servo.control.arm_clearance import STOP
from push_servo.park.approach import MAX_TURNS_IN_A_ROW, plane_of, wait_step
from push_servo.park.motion import behind_contact, desired_point, waypoint
from push_servo.park.phases import (
    TRANSITIONS,
    Outcome,
    Phase,
    SupervisorState,
    initial_state,
    pack,
    unpack_state,
)
from push_servo.park.planner import Move, plan
from push_servo.park.push_phase import law_time, push_step, update_stall
from push_servo.park.steps import STEPS, advance
from push_servo.park.top_plane import push_height
from push_servo.pushing.plan import PushPlan
from push_servo.scene.scenario import ParkConfig, Scenario

START = (0.52, 0.02, 93.0)  # the default scenario's start and goal
DONE_STATE = [0.5, 0.0, 0.0]  # rho (px), alpha, phi within the tolerances


def _rotate(yaw_deg, v):
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s], [s, c]]) @ v


def _run(
    bench,
    *,
    pose,
    polar_in_push=None,
    until,
    t_max=60.0,
    t0=0.0,
    markers=None,
    state=None,
    valid=None,
    polar_at=None,
):
    """Advances the supervisor over frames at the camera rate (the box
    standing still at ``pose``, or at ``pose(state, t)``) until
    ``until(state)``. The markers follow
    their desired points exactly (or ``markers(state, t)``); the features
    are seen while ``valid(state, t)`` (always by default). The polar
    state is ``polar_at(state, t)`` (None: the polar law's), else
    ``polar_in_push`` in PUSH. Returns the
    state and the phases visited, in order."""
    if state is None:
        state = initial_state()
    t = max(t0, state.t_last)
    visited = [state.phase]
    while not until(state) and t < t_max:
        t += bench.setup.period
        pushing = state.phase == Phase.PUSH
        frame = bench.frame(
            t=t,
            pose=pose(state, t) if callable(pose) else pose,
            plan=state.plan if state.push_plan() else None,
            polar_state=polar_at(state, t)
            if polar_at
            else (polar_in_push if pushing else None),
            valid=True if valid is None else valid(state, t),
            markers_W=markers(state, t)
            if markers
            else bench.tracked_markers_W(state=state, t=t),
        )
        state = advance(frame, state, bench.setup)
        if state.phase != visited[-1]:
            visited.append(state.phase)
    return state, visited


def test_state_round_trips_through_its_vectors():
    state = initial_state()
    state.phase, state.clock, state.turned = Phase.TURN, 3.25, True
    state.H_last = np.arange(9.0).reshape(3, 3)
    state.arms[1].pusher, state.arms[1].p1 = 1, np.array([0.1, 0.2, 0.3])
    again = unpack_state(vector=pack(state), arms=[pack(a) for a in state.arms])
    assert again.phase is Phase.TURN and again.turned and again.clock == 3.25
    np.testing.assert_array_equal(again.H_last, state.H_last)
    assert again.arms[1].pusher == 1 and again.arms[0].pusher == 0
    np.testing.assert_array_equal(again.arms[1].p1, [0.1, 0.2, 0.3])


def test_every_phase_has_a_step_and_a_row():
    assert set(STEPS) == set(Phase) == set(TRANSITIONS)


def test_plan_pushes_towards_the_goal_from_the_arms_side():
    bench = Bench()
    frame = bench.frame(t=0.04, pose=START)
    move = plan(
        corners=frame.corners_left,
        H_IO=frame.H_IO,
        target_corners=bench.models.target_corners,
        p_arms=frame.markers,
        size=bench.models.box_size,
        gains=bench.setup.gains,
        config=bench.setup.config,
        may_turn=True,
    )
    assert isinstance(move, Move) and move.turn is None
    # Predicted to park.
    assert move.prediction[0] == 1.0 and move.prediction[1] < 0.01
    # The motion axis in the world points at the goal (+x), within 20 deg.
    y_W = _rotate(START[2], move.push.y_obj)
    goal = np.subtract(Scenario().box.goal[:2], START[:2])
    cos = y_W @ goal / np.linalg.norm(goal)
    assert cos > math.cos(math.radians(20))
    # Both pushing points on the face the push moves (outward normal -y),
    # which looks towards the arms (world -x).
    half = np.array(bench.size[:2]) / 2
    for p in move.push.p_obj:
        assert np.min(np.abs(np.abs(p) - half)) < 1e-9
        assert p @ move.push.y_obj < 0
    assert _rotate(START[2], -move.push.y_obj)[0] < -0.9
    # The left arm (world +y) takes the point nearer it.
    p_W = [_rotate(START[2], p) for p in move.push.p_obj]
    left = move.pushers[0]
    assert p_W[left][1] > p_W[1 - left][1]


def test_a_box_that_must_turn_first_gets_a_couple():
    bench = Bench()
    frame = bench.frame(t=0.04, pose=(0.625, 0.021, 117.1))
    state, phase = wait_step(frame, initial_state(), bench.setup)
    assert phase == Phase.ABOVE and state.turning and state.pushes == 0
    assert state.turn_target > math.radians(bench.setup.config.turn_tol_deg)
    # The two contact points: opposite faces, opposite push directions.
    a, b = state.arms
    np.testing.assert_allclose(a.inward, -b.inward, atol=1e-12)


def test_the_phases_follow_the_table_to_done():
    bench = Bench()
    state, visited = _run(
        bench,
        pose=START,
        polar_in_push=DONE_STATE,
        until=lambda s: s.phase in (Phase.DONE, Phase.FAILED),
    )
    assert visited == [
        Phase.WAIT,
        Phase.ABOVE,
        Phase.DOWN,
        Phase.CONTACT,
        Phase.PUSH,
        Phase.RETREAT,
        Phase.DONE,
    ]
    assert state.pushes == 1 and not state.stalled
    assert state.outcome == Outcome.PARKED


def test_a_turn_is_followed_by_a_lift_and_a_new_plan():
    config = dc.replace(ParkConfig(), stall_time=1.0)
    bench = Bench(config=config)
    _, visited = _run(
        bench,
        pose=(0.625, 0.021, 117.1),  # the box does not turn: a stall
        until=lambda s: s.phase in (Phase.LIFT, Phase.FAILED),
    )
    assert visited == [
        Phase.WAIT,
        Phase.ABOVE,
        Phase.DOWN,
        Phase.CONTACT,
        Phase.TURN,
        Phase.RETREAT,
        Phase.WAIT,
        Phase.LIFT,
    ]


def _segments(state):
    """Each arm's segment: its length and its minimum-jerk peak speed
    (1.875 x distance / time)."""
    for arm in state.arms:
        distance = float(np.linalg.norm(arm.p1 - arm.p0))
        yield distance, 1.875 * distance / arm.T


def test_the_move_over_after_a_lift_keeps_to_the_approach_speed():
    """After a turn the arms lift and move over to the push's contact
    points: that segment takes the approach speed's time (1.875 x
    distance / speed: the minimum-jerk peak at approach_speed), not
    min_segment_time (wide seed 1005: 0.4 m in 0.5 s drove a fingertip
    down to 4 cm above the table). So does DOWN, from the transit height
    (the fingertips ``clearance`` above the top) to the push height
    (0.66 m/s in min_segment_time drove wide seed 1000's fingertip onto
    the table); the short move onto the face (CONTACT) keeps
    min_segment_time."""
    config = dc.replace(ParkConfig(), stall_time=1.0)
    bench = Bench(config=config)
    state, _ = _run(
        bench,
        pose=(0.625, 0.021, 117.1),  # the box does not turn: a stall
        until=lambda s: s.phase == Phase.ABOVE and s.moves == 2,
    )
    for distance, peak in _segments(state):
        assert distance > 0.1  # over to another face
        assert peak == pytest.approx(config.approach_speed, rel=1e-9)
    state, _ = _run(
        bench,
        pose=(0.625, 0.021, 117.1),
        state=state,
        until=lambda s: s.phase == Phase.DOWN,
    )
    for distance, peak in _segments(state):
        assert distance == pytest.approx(bench.setup.transit_height, rel=0.05)
        assert peak == pytest.approx(config.approach_speed, rel=1e-9)
    state, _ = _run(
        bench,
        pose=(0.625, 0.021, 117.1),
        state=state,
        until=lambda s: s.phase == Phase.CONTACT,
    )
    assert all(arm.T == config.min_segment_time for arm in state.arms)


def test_a_turn_that_only_creeps_ends_at_its_time_budget():
    """The box turns the planned way, but only by a step of 0.5 deg every
    2 s (improving the stall monitor's |phi| each time): the
    stall monitor alone never ends the turn (wide seed 1003 sat 40 s in
    TURN); its budget does, the planned angle at the commanded rate plus
    stall_time, and the push is planned next."""
    bench = Bench()
    config = bench.setup.config
    start = (0.625, 0.021, 117.1)
    began = {}

    def creeping(state, t):
        if state.phase != Phase.TURN:
            return (*start[:2], start[2] + began.get("yaw", 0.0))
        began.setdefault("t", t)
        began.setdefault("clock", state.clock)
        steps = math.floor((t - began["t"]) / 2.0)
        began["yaw"] = state.turn_sense * 0.5 * steps
        return (*start[:2], start[2] + began["yaw"])

    state, visited = _run(
        bench,
        pose=creeping,
        until=lambda s: "clock" in began and s.phase != Phase.TURN,
        t_max=120.0,
    )
    assert visited[-2:] == [Phase.TURN, Phase.RETREAT]
    planned = math.degrees(state.turn_target) / config.turn_rate_deg_s
    spent = state.clock - began["clock"]
    budget = planned + config.stall_time
    assert budget <= spent <= budget + 2 * bench.setup.period
    # It had turned, by creeps, less than planned (not a settled turn).
    assert abs(began["yaw"]) < math.degrees(state.turn_target)


@functools.cache
def _pushing_state() -> SupervisorState:
    state, _ = _run(Bench(), pose=START, until=lambda s: s.phase == Phase.PUSH)
    return state


def _pushing(bench) -> SupervisorState:
    """The state at the first update in PUSH (a copy)."""
    state = _pushing_state().copy()
    assert state.phase == Phase.PUSH
    return state


def test_a_stall_ends_the_push_and_the_episode_fails():
    bench = Bench()
    state = _pushing(bench)
    # No progress since the plan (a stall with progress plans again:
    # test_park_replan).
    stuck = [state.move_rho + 1.0, 0.0, state.move_phi + 0.01]
    start = state.clock
    state, visited = _run_from(bench, state, polar_state=stuck)
    assert visited[:2] == [Phase.RETREAT, Phase.FAILED]
    assert state.stalled and state.outcome == Outcome.PUSH_STALLED
    # It gave up after stall_time, not before.
    stall = bench.setup.config.stall_time
    assert state.clock - start >= stall


@pytest.mark.parametrize("phase", [Phase.PUSH, Phase.TURN])
def test_arms_too_near_end_the_move(phase):
    """The default start (a push) and seed 3's (a turn first): the move
    goes on while the arms are apart and ends, the arms retreating, as
    soon as they are nearer than ``STOP`` (a push as a stall)."""
    bench = Bench()
    pose = START if phase == Phase.PUSH else (0.625, 0.021, 117.1)
    state, _ = _run(bench, pose=pose, until=lambda s: s.phase == phase)
    frame = bench.frame(
        t=state.t_last + bench.setup.period, pose=pose, plan=state.plan
    )
    step = STEPS[phase]
    assert step(frame, state, bench.setup)[1] == phase
    after, next_phase = step(
        dc.replace(frame, clearance=0.5 * STOP), state, bench.setup
    )
    assert next_phase == Phase.RETREAT
    assert after.stalled == after.arms_near == (phase == Phase.PUSH)


@pytest.mark.parametrize("rho0", [1.5, 60.0, 160.0, 400.0])
def test_law_time_is_the_time_of_the_capped_law(rho0):
    """The closed form against Euler steps of rho' = -min(k rho, v_max)."""
    k, v_max, tol, dt = 0.25, 40.0, 2.0, 1e-4
    rho, t = rho0, 0.0
    while rho > tol:
        rho -= min(k * rho, v_max) * dt
        t += dt
    dut = law_time(rho0=rho0, rho_tol=tol, k_rho=k, max_speed=v_max)
    assert dut == pytest.approx(t, rel=1e-4, abs=2 * dt)


def test_a_push_that_only_creeps_ends_at_its_time_budget():
    """rho falls by 0.6 px every 2 s (each step improves the stall
    monitor's best rho): the stall monitor alone never ends the push
    (shipped seed 4022 crept so until the 45 s limit); its budget does,
    the law's time from the planned rho plus stall_time. The push made
    progress and left an error another move can take: a new plan."""
    bench = Bench()
    config = bench.setup.config
    state = _pushing(bench)
    start, rho0 = state.clock, state.move_rho
    t0 = state.t_last

    def creeping(s, t):
        if s.phase != Phase.PUSH:
            return None
        return [rho0 - 0.6 * math.floor((t - t0) / 2.0), 0.0, 0.01]

    state, visited = _run(
        bench,
        pose=START,
        polar_in_push=None,
        state=state,
        until=lambda s: s.phase != Phase.PUSH,
        t_max=t0 + 120.0,
        polar_at=creeping,
    )
    assert visited[-1] == Phase.RETREAT and state.overdue
    budget = config.stall_time + law_time(
        rho0=rho0,
        rho_tol=config.rho_tol_px,
        k_rho=config.k_rho,
        max_speed=config.max_push_speed_px,
    )
    spent = state.clock - start
    assert budget <= spent <= budget + 2 * bench.setup.period
    state, visited = _run(
        bench,
        pose=START,
        state=state,
        until=lambda s: s.phase != Phase.RETREAT,
        t_max=state.t_last + 30.0,
    )
    assert state.phase == Phase.WAIT and not state.overdue


def test_an_overdue_push_with_nothing_left_to_take_is_named():
    """A push that creeps but is overdue at the goal's position (rho under
    terminal_rho_px, phi small, the box 3 mm from the goal's centre): no
    other move can take what is left. The box is within the task's
    tolerance in the image, so the episode ends DONE, "parked within the
    task's tolerance" (``NEAREST``; FAILED "push overdue" before)."""
    bench = Bench()
    state = _pushing(bench)
    state.move_rho = 9.0
    t0 = state.t_last
    goal = bench.scenario.box.goal

    def creeping(s, t):
        if s.phase not in (Phase.PUSH, Phase.RETREAT):
            return None
        return [8.0 - 0.6 * math.floor((t - t0) / 2.0), 0.0, 0.01]

    state, visited = _run(
        bench,
        pose=(goal[0] + 0.003, goal[1], goal[2]),
        state=state,
        until=lambda s: s.phase in (Phase.DONE, Phase.FAILED),
        t_max=t0 + 60.0,
        polar_at=creeping,
    )
    assert state.overdue
    assert visited[-2:] == [Phase.RETREAT, Phase.DONE]
    assert state.outcome == Outcome.NEAREST


def _run_from(bench, state, *, polar_state, t_max=30.0):
    """From ``state``, with a scripted polar state in PUSH: the phases
    visited after PUSH."""
    state, visited = _run(
        bench,
        pose=START,
        polar_in_push=polar_state,
        until=lambda s: s.phase in (Phase.DONE, Phase.FAILED),
        state=state,
        t_max=state.t_last + t_max,
    )
    return state, [p for p in visited if p != Phase.PUSH]


def test_lost_features_hold_the_arms_and_the_clock():
    bench = Bench()
    state = _pushing(bench)
    t = state.t_last + bench.setup.period
    frame = bench.frame(t=t, pose=START, plan=state.plan, valid=False)
    held = advance(frame, state, bench.setup)
    assert held.phase == Phase.PUSH and not held.enabled
    assert held.clock == pytest.approx(state.clock + bench.setup.period)
    later = advance(
        bench.frame(t=t + 1.0, pose=START, plan=state.plan, valid=False),
        held,
        bench.setup,
    )
    assert later.clock == held.clock  # the phase clock stops
    for arm, before in zip(later.arms, held.arms, strict=True):
        np.testing.assert_array_equal(arm.pd, before.pd)
        p, _ = desired_point(state=later, arm=arm, t=t + 2.0)
        np.testing.assert_array_equal(p, arm.pd)  # held still


def _push_axis(state, frame, bench, arm):
    """The arm's push direction on the nominal top plane (unit, 3-D)."""
    a, b = (
        waypoint(
            frame=frame,
            rig=bench.rig,
            plane=plane_of(state),
            q_obj=behind_contact(arm, behind=behind),
        )[0]
        for behind in (0.0, -0.01)
    )
    return (b - a) / np.linalg.norm(b - a)


def test_a_box_lagging_its_heading_advances_the_outer_pusher():
    bench = Bench()
    state = _pushing(bench)
    frame = bench.frame(
        t=state.t_last + bench.setup.period, pose=START, plan=state.plan
    )
    push = PushPlan.from_vector(state.plan)
    r_x = np.array([push.p_obj[a.pusher] @ push.x_obj for a in state.arms])
    outer = int(np.argmax(r_x))  # on the right of the motion axis
    lag = 0.03  # rad, under max_turn_lag_deg
    along = {}
    for lagging in (0.0, lag):
        after, phase = push_step(
            frame,
            dc.replace(state, theta_ref=frame.heading() + lagging),
            bench.setup,
        )
        assert phase == Phase.PUSH
        along[lagging] = np.array(
            [
                arm.pd @ _push_axis(after, frame, bench, arm)
                for arm in after.arms
            ]
        )
    advanced = along[lag] - along[0.0]
    # A left turn lags: the outer pusher goes ahead, the inner one back,
    # each by the lag times its lever arm (P1 eq. 5), unless capped.
    assert advanced[outer] > 0 > advanced[1 - outer]
    expected = bench.setup.config.k_turn * lag * (r_x[outer] - r_x[1 - outer])
    assert advanced[outer] - advanced[1 - outer] == pytest.approx(
        expected, rel=0.05
    )


def test_a_push_ended_by_the_arms_names_them():
    """A push ended because the arms came too near, with no move worth
    making after it, fails as ``ARMS_TOO_NEAR``, not as a stall."""
    bench = Bench()
    state = _pushing(bench)
    stuck = [state.move_rho + 1.0, 0.0, state.move_phi + 0.01]
    frame = bench.frame(
        t=state.t_last + bench.setup.period,
        pose=START,
        plan=state.plan,
        polar_state=stuck,
    )
    state, phase = push_step(
        dc.replace(frame, clearance=0.5 * STOP), state, bench.setup
    )
    assert phase == Phase.RETREAT
    state.phase = phase
    state, visited = _run_from(bench, state, polar_state=stuck)
    assert visited[-1] == Phase.FAILED
    assert state.outcome == Outcome.ARMS_TOO_NEAR


def test_a_stopped_law_has_the_pushers_let_go():
    """Near the goal the forward-only law stops the box when the goal is
    beside it (v = 0). The pushers' leads, built up while pushing, would
    carry it on (seeded seed 14 crept from 2.9 to 4.3 px in 6 s, and ended
    13.5 mm off), and so would the servo's force (wide seed 1003): with v
    = 0 their desired points stand ``preload`` behind the faces."""
    bench = Bench()
    config = bench.setup.config
    state = _pushing(bench)
    frame = bench.frame(
        t=state.t_last + bench.setup.period, pose=START, plan=state.plan
    )
    assert frame.object_velocity[0] > 0.0
    lead = 0.015
    for arm in state.arms:
        arm.pd = arm.pd + lead * _push_axis(state, frame, bench, arm)
    stopped = dc.replace(frame, object_velocity=np.zeros(2))
    for case, v_frame in (("moving", frame), ("stopped", stopped)):
        after, phase = push_step(v_frame, state, bench.setup)
        assert phase == Phase.PUSH
        for arm in after.arms:
            axis = _push_axis(after, frame, bench, arm)
            contact, _ = waypoint(
                frame=frame,
                rig=bench.rig,
                plane=plane_of(after),
                q_obj=behind_contact(arm, behind=config.fingertip_radius),
                height=bench.setup.models.push_height,
            )
            ahead = (arm.pd - contact) @ axis
            if case == "moving":
                assert ahead > config.preload + 0.005
            else:
                assert ahead == pytest.approx(-config.preload, abs=1e-6)


def test_features_never_seen_end_in_failed_at_the_wait_timeout():
    bench = Bench()
    state, t = initial_state(), 0.0
    timeout = bench.setup.config.wait_timeout
    while state.phase == Phase.WAIT and t < 2 * timeout:
        t += bench.setup.period
        frame = bench.frame(
            t=t, pose=START, markers_W=HOME_MARKERS_W, valid=False
        )
        state = advance(frame, state, bench.setup)
    assert state.phase == Phase.FAILED
    assert state.outcome == Outcome.NOT_SEEN
    assert timeout < t <= timeout + 2 * bench.setup.period


def test_a_step_that_breaks_the_table_is_refused(monkeypatch):
    bench = Bench()
    monkeypatch.setitem(STEPS, Phase.WAIT, lambda f, s, c: (s, Phase.PUSH))
    frame = bench.frame(t=0.04, pose=START)
    with pytest.raises(RuntimeError, match="TRANSITIONS"):
        advance(frame, initial_state(), bench.setup)


def test_a_blocked_approach_ends_in_failed_within_its_timeout():
    """The markers stay at home (an arm that cannot move): the episode
    ends when the first move should have ended, plus its settling and the
    approach timeout, with the outcome named."""
    bench = Bench()
    config = bench.setup.config
    above = []

    def until(s):
        if s.phase == Phase.ABOVE and not above:
            above.append(max(a.t0 + a.T for a in s.arms))
        return s.phase in (Phase.DONE, Phase.FAILED)

    state, visited = _run(
        bench,
        pose=START,
        markers=lambda s, t: HOME_MARKERS_W,
        until=until,
    )
    assert visited == [Phase.WAIT, Phase.ABOVE, Phase.FAILED]
    assert state.outcome == Outcome.APPROACH_BLOCKED
    segment_end = above[0]
    limit = config.segment_settle_time + config.approach_timeout
    assert state.clock <= segment_end + limit + 2 * bench.setup.period
    assert state.clock >= segment_end + limit - 2 * bench.setup.period
    # The arms hold where they are, not at the waypoint they missed.
    for arm in state.arms:
        np.testing.assert_array_equal(arm.p0, arm.p1)


def test_features_lost_for_too_long_end_the_episode():
    bench = Bench()
    timeout = bench.setup.config.features_lost_timeout
    lost_from = []

    def valid(state, t):
        if state.phase == Phase.DOWN and not lost_from:
            lost_from.append(t)
        return not lost_from

    state, visited = _run(
        bench,
        pose=START,
        valid=valid,
        until=lambda s: s.phase in (Phase.DONE, Phase.FAILED),
    )
    assert visited == [Phase.WAIT, Phase.ABOVE, Phase.DOWN, Phase.FAILED]
    assert state.outcome == Outcome.FEATURES_LOST
    assert state.t_last - lost_from[0] == pytest.approx(timeout, abs=0.1)


def test_no_face_towards_the_arms_is_refused():
    # The start's position with the goal heading: no turn to the goal
    # heading either (``planner.heading_turn``).
    config = dc.replace(ParkConfig(), arm_side_cone_deg=0.1)
    bench = Bench(config=config)
    state, visited = _run(
        bench,
        pose=(START[0], START[1], bench.scenario.box.goal[2]),
        until=lambda s: s.phase in (Phase.DONE, Phase.FAILED),
    )
    assert visited == [Phase.WAIT, Phase.FAILED]
    assert state.outcome == Outcome.REFUSED


@pytest.mark.parametrize("box_height", [0.10, 0.117, 0.15, 0.20])
def test_the_fingertips_push_at_mid_height_or_with_the_marker_at_the_top(
    box_height,
):
    """The tool's marker 0.075 m above its fingertip: the fingertip centre
    at the box's mid-height (low boxes) or the marker at the top face."""
    marker_above = 0.075
    dut = push_height(
        box_height=box_height, marker_above_fingertip=marker_above
    )
    fingertip = box_height + dut - marker_above
    assert dut >= 0.0
    assert fingertip == pytest.approx(max(box_height / 2, box_height - 0.075))


def test_down_and_the_push_hold_the_markers_at_the_push_height():
    """With a push height, DOWN's and CONTACT's segments end that far
    above the top plane, and the push's desired points stay there."""
    height = 0.02
    bench = Bench(push_height=height)
    state, visited = _run(
        bench, pose=START, until=lambda s: s.phase == Phase.CONTACT
    )
    plane = plane_of(state)
    for arm in state.arms:
        assert plane.n @ arm.p1 - plane.d == pytest.approx(height, abs=1e-9)
    state, _ = _run(
        bench, pose=START, state=state, until=lambda s: s.phase == Phase.PUSH
    )
    state, _ = _run(
        bench,
        pose=START,
        state=state,
        until=lambda s: s.clock > state.clock + 1.0,
    )
    assert state.phase == Phase.PUSH
    for arm in state.arms:
        assert plane.n @ arm.pd - plane.d == pytest.approx(height, abs=1e-6)


@pytest.mark.parametrize("phi", [0.0, 0.05])
def test_a_push_that_holds_still_stalls_whatever_its_error(phi):
    """rho and phi that never improve stall after stall_time, also with
    phi exactly 0 (the monitor's 'nothing measured yet' was 0.0, so an
    exact 0 reset its clock every frame); a fresh monitor measures from
    its first frame."""
    bench = Bench()
    config, period = bench.setup.config, bench.setup.period
    state = initial_state()
    assert not update_stall(state, x=[30.0, 0.0, phi], setup=bench.setup)
    assert state.best_rho == 30.0 and state.best_phi == phi
    frames = round(config.stall_time / period)
    stalled = [
        update_stall(state, x=[30.0, 0.0, phi], setup=bench.setup)
        for _ in range(frames)
    ]
    assert stalled[-1] and not stalled[-3]
    state.reset_stall()
    assert not update_stall(state, x=[30.0, 0.0, phi], setup=bench.setup)


@pytest.mark.parametrize("turns", [1, 2])
def test_a_turn_follows_a_turn_only_when_no_push_is_feasible(turns):
    """Right after a turn the planner plans a push; when none is feasible
    from there (wide seeds 1000 and 1001 were refused so) a second turn is
    planned, but not a third in a row."""
    bench = Bench()
    pose = (0.55, 0.05, 0.0)  # no push from here, a turn and a push are
    frame = bench.frame(t=0.0, pose=pose)
    after_turn = dc.replace(
        initial_state(), moves=turns, turned=True, turns_in_a_row=turns
    )
    state, phase = wait_step(frame, after_turn, bench.setup)
    if turns < MAX_TURNS_IN_A_ROW:
        assert phase == Phase.LIFT
        assert state.turning and state.turns_in_a_row == turns + 1
    else:
        assert phase == Phase.FAILED
        assert state.outcome == Outcome.REFUSED
