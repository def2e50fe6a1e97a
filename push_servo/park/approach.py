"""The steps of the moves around a push: plan (WAIT), approach, retreat.

- ``wait_step`` (WAIT): fits the top plane, plans from the current image
  (``park.planner``, with the arms' reach test of ``park.reach`` when the
  frame has the arms' bases) and starts the first move: ``LIFT``
  (straight up until the fingertips stand ``clearance`` above the top
  plane, ``Setup.transit_height``) after a push or a turn, when the
  fingertips stand beside the box at push height, else ``ABOVE``.
- ``move_step`` (LIFT, ABOVE, DOWN, CONTACT): once every arm's segment has
  ended (and settled for ``segment_settle_time``), starts the next one:
  to the fingertips ``clearance`` above the top plane and ``standoff``
  behind the contact point, down
  to the top plane, then forward until the fingertip touches the face
  (the marker at the contact point, less the fingertip radius, plus a
  ``preload``); at contact it hands over to ``TURN`` or ``PUSH``.
- ``start_retreat`` and ``retreat_step`` (RETREAT): straight back from the
  faces at push height, then ``DONE`` (``FAILED`` after a stall), or
  ``WAIT`` to plan the push after a turn.

Each step is pure: it returns a new state and the next phase.
"""

import dataclasses as dc

import numpy as np

from push_servo.park.frame import Frame
from push_servo.park.in_view import (
    home_markers_in_target,
    home_markers_in_view,
)
from push_servo.park.motion import (
    behind_contact,
    segments_done,
    stagger,
    start_segment,
    waypoint,
)
from push_servo.park.phases import (
    Outcome,
    Phase,
    Setup,
    SupervisorState,
    target_in_view,
)
from push_servo.park.planner import (
    AT_GOAL_NO_TURN,
    AT_GOAL_NO_TURN_NOW,
    NO_PROGRESS,
    NO_PUSH,
    Refused,
    plan,
)
from push_servo.park.progress import (
    at_goal,
    made_progress,
    near_enough,
    worth_another_move,
)
from push_servo.park.reach import levelled_bases, reach_test
from push_servo.park.still_box import still_plane
from push_servo.park.top_plane import Plane
from push_servo.park.vertical import estimated_up
from push_servo.pushing.plan import refused_plan
from push_servo.pushing.polar_state import (
    apply_homography,
    polar_state_from_corners,
)

MAX_TURNS_IN_A_ROW = 2
"""A turn is planned right after a turn only when no push is feasible
from there, and so at most this many turns in a row (wide seeds 1000 and
1001 were refused the push right after their first turn)."""
REFUSAL_OUTCOMES = {
    NO_PUSH: Outcome.REFUSED,
    AT_GOAL_NO_TURN: Outcome.REFUSED_AT_GOAL,
    AT_GOAL_NO_TURN_NOW: Outcome.REFUSED_AT_GOAL_NOW,
    NO_PROGRESS: Outcome.NO_PROGRESS,
}
"""The supervisor's outcome for each of the planner's refusals."""


def plane_of(state: SupervisorState) -> Plane:
    return Plane(n=state.plane_n, d=state.plane_d)


def up_of(frame: Frame, plane: Plane, setup: Setup) -> np.ndarray:
    """The world's up in the reconstruction (``vertical.estimated_up``),
    along which the waypoints are raised over the top plane."""
    return estimated_up(
        bases=frame.bases, X_WB=setup.models.X_WB, fallback=plane.n
    )


def _move(state, arm, *, frame, setup, behind, height, speed, start=None):
    """Starts ``arm``'s segment to the point ``behind`` its contact point,
    ``height`` above the top plane."""
    plane = plane_of(state)
    end, _ = waypoint(
        frame=frame,
        rig=setup.models.rig,
        plane=plane,
        q_obj=behind_contact(arm, behind=behind),
        height=height,
        up=up_of(frame, plane, setup),
    )
    start_segment(
        arm,
        start=arm.p1 if start is None else start,
        end=end,
        clock=state.clock,
        speed=speed,
        min_time=setup.config.min_segment_time,
    )


def next_move(*, inputs: dict, turned: bool, turns_in_a_row: int):
    """The planner's move (``planner.plan`` of ``inputs``): no turn first
    right after a turn, unless no push is feasible from there and fewer
    than ``MAX_TURNS_IN_A_ROW`` turns have been made since the last push.
    """
    move = plan(**inputs, may_turn=not turned)
    if (
        isinstance(move, Refused)
        and turned
        and turns_in_a_row < MAX_TURNS_IN_A_ROW
    ):
        move = plan(**inputs, may_turn=True)  # No push from here: turn.
    return move


def wait_step(
    frame: Frame, state: SupervisorState, setup: Setup
) -> tuple[SupervisorState, Phase]:
    """WAIT: plan, fit the top plane and start the first move (DONE when
    the last move, a turn, left the box parked in the image: ``rho`` under
    ``rho_tol_px`` or the box at its goal's position, ``at_goal``, with
    ``|phi|`` under ``phi_tol_deg``)."""
    state = state.copy()
    models, config = setup.models, setup.config
    # rho and phi do not depend on the push direction.
    x = polar_state_from_corners(
        corners=frame.corners_left,
        target_corners=target_in_view(models=models, transfer=frame.transfer),
        y_obj=np.array([0.0, 1.0]),
        size=models.box_size,
    )
    if (
        state.moves > 0
        and (x[0] < config.rho_tol_px or at_goal(frame, setup))
        and abs(np.degrees(x[2])) < config.phi_tol_deg
    ):
        state.outcome = Outcome.PARKED  # Parked by the last move.
        return state, Phase.DONE
    if not np.all(np.isfinite(state.home_markers)):
        # The first plan: the arms at home (``home_markers_in_view``).
        state.home_markers = home_markers_in_target(
            markers=frame.markers, transfer=frame.transfer
        )
    plane = still_plane(rig=models.rig, frame=frame, state=state)
    up = up_of(frame, plane, setup)
    inputs = dict(
        corners=frame.corners_left,
        H_IO=frame.H_IO,
        target_corners=target_in_view(models=models, transfer=frame.transfer),
        p_arms=home_markers_in_view(state=state, transfer=frame.transfer),
        size=models.box_size,
        gains=setup.gains,
        config=config,
        within_reach=None
        if frame.bases is None
        else reach_test(
            bases=levelled_bases(
                bases=frame.bases,
                X_WB=models.X_WB,
                n_Cl=up,
            ),
            rig=models.rig,
            plane=plane,
            height=models.push_height,
        ),
    )
    move = next_move(
        inputs=inputs, turned=state.turned, turns_in_a_row=state.turns_in_a_row
    )
    if isinstance(move, Refused):
        state.plan = refused_plan()
        if near_enough(frame, setup):
            state.outcome = Outcome.NEAREST  # As near as the moves can.
            return state, Phase.DONE
        state.outcome = REFUSAL_OUTCOMES[move.reason]
        return state, Phase.FAILED
    state.prediction = move.prediction
    state.moves += 1
    state.move_rho, state.move_phi = float(x[0]), abs(float(x[2]))
    if move.turn is None:
        state.pushes += 1
        state.turned = False
        state.turns_in_a_row = 0
    else:
        state.turns_in_a_row += 1
    state.plan = move.push.to_vector()
    state.plane_n, state.plane_d = plane.n, plane.d
    state.plane_scale = frame.zoom
    # After a push or a turn the fingertips stand beside the box.
    lift = state.moves > 1
    for p, arm in zip(frame.p_ClT, state.arms, strict=True):
        arm.view_p = np.asarray(p, float).copy()  # The box is seen from here.
    for arm, pusher in zip(state.arms, move.pushers, strict=True):
        arm.pusher = pusher
        arm.point = move.push.p_obj[pusher].copy()
        arm.inward = move.push.y_obj.copy()
    if move.turn is not None:
        state.turning = True
        state.turn_H_plan = frame.H_IO.copy()
        state.turn_T_plan = (
            np.eye(3) if frame.transfer is None else frame.transfer
        )
        state.turn_H_start = np.full((3, 3), np.nan)
        state.turn_angle = 0.0
        state.turn_sense = move.turn.sense
        state.turn_target = move.turn.angle
        for i, arm in enumerate(state.arms):
            arm.point = move.turn.points[i].copy()
            arm.inward = move.turn.inward[i].copy()
    for i, arm in enumerate(state.arms):
        start = frame.p_ClT[i]
        if lift:
            # Up to the transit height over the top plane.
            rise = setup.transit_height - float(plane.n @ start - plane.d)
            start_segment(
                arm,
                start=start,
                end=start + max(rise, 0.0) / max(float(up @ plane.n), 0.5) * up,
                clock=state.clock,
                speed=config.approach_speed,
                min_time=config.min_segment_time,
            )
        else:
            _move(
                state,
                arm,
                frame=frame,
                setup=setup,
                behind=config.fingertip_radius + config.standoff,
                height=setup.transit_height,
                speed=config.approach_speed,
                start=start,
            )
    return state, Phase.LIFT if lift else Phase.ABOVE


def _begin_contact(frame: Frame, state: SupervisorState) -> None:
    """At contact: the desired points start where the segments ended, and
    the push's (or the turn's) feedback starts from this frame."""
    for arm in state.arms:
        arm.pd = arm.p1.copy()
        arm.vd = np.zeros(3)
        arm.turn_lead = 0.0
    state.theta_ref = frame.heading()
    state.G_last = frame.object_frame[0:2].copy()
    state.H_last = frame.H_IO.copy()
    state.slip = 0.0
    state.slip_zoom = frame.zoom
    state.turn_H0 = frame.H_IO.copy()
    state.turn_T0 = np.eye(3) if frame.transfer is None else frame.transfer
    state.touch_t0 = state.clock
    state.reset_stall()
    state.settle = 0.0


def move_step(
    frame: Frame, state: SupervisorState, setup: Setup
) -> tuple[SupervisorState, Phase]:
    """LIFT, ABOVE, DOWN, CONTACT: the next segment once all have ended
    and every marker has reached its segment's end (else, after
    ``approach_timeout``, FAILED: the approach is blocked)."""
    config = setup.config
    if not segments_done(state, margin=config.segment_settle_time):
        return state, state.phase
    state = state.copy()
    short = max(
        float(np.linalg.norm(p - arm.p1))
        for p, arm in zip(frame.p_ClT, state.arms, strict=True)
    )
    if short > config.approach_tolerance:
        state.blocked_time += setup.period
        if state.blocked_time < config.approach_timeout:
            return state, state.phase
        hold_here(frame, state, setup)
        state.outcome = Outcome.APPROACH_BLOCKED
        return state, Phase.FAILED
    state.blocked_time = 0.0
    phase = state.phase
    if phase == Phase.CONTACT:
        _begin_contact(frame, state)
        return state, Phase.TURN if state.turning else Phase.PUSH
    standoff = config.fingertip_radius + config.standoff
    behind, height, after = {
        Phase.LIFT: (standoff, setup.transit_height, Phase.ABOVE),
        Phase.ABOVE: (standoff, setup.models.push_height, Phase.DOWN),
        Phase.DOWN: (
            config.fingertip_radius - config.preload,
            setup.models.push_height,
            Phase.CONTACT,
        ),
    }[phase]
    for arm in state.arms:
        _move(
            state,
            arm,
            frame=frame,
            setup=setup,
            behind=behind,
            height=height,
            # CONTACT takes min_segment_time: the timing the shipped
            # campaign parks with (the speed-limited timing, 1.875 x
            # distance / speed, was never in effect for it; see README).
            # The move over to the next contact point after a LIFT is at
            # the approach speed, as the first one from WAIT: in
            # min_segment_time, 0.3-0.5 m over the box to a new face asked
            # 1-2 m/s of the arms, which left their markers 0.35 m behind
            # and drove a fingertip down to 4 cm above the table and the
            # arms into each other (wide seed 1005 after a move of the
            # camera). So is DOWN, from the transit height: 0.1 + 0.075 m
            # in min_segment_time (0.66 m/s) drove wide seed 1000's
            # fingertip onto the table at 675 N and 1001's link 7 into
            # the box at 2.8 kN.
            speed=None if phase == Phase.DOWN else config.approach_speed,
        )
    if phase == Phase.LIFT:
        stagger(state.arms)
    return state, after


def box_last_seen(frame: Frame, state: SupervisorState) -> Frame:
    """The frame with the box's corners where they were last seen (left,
    and right as last seen there), carried through any change of the
    target transfer since (a zoom maps every image point exactly)."""
    left, right = state.seen_corners, state.seen_corners_right
    if frame.transfer is not None:
        M = np.asarray(frame.transfer) @ np.linalg.inv(state.seen_transfer)
        left = apply_homography(H=M, p=left)
        right = apply_homography(H=M, p=right)
    return dc.replace(
        frame, corners_left=left, corners_right=right, box_valid=(True, True)
    )


def hold_here(frame: Frame, state: SupervisorState, setup: Setup) -> None:
    """Every marker holds where the controller sees it now."""
    for p, arm in zip(frame.p_ClT, state.arms, strict=True):
        start_segment(
            arm,
            start=p,
            end=p,
            clock=state.clock,
            speed=setup.config.approach_speed,
            min_time=setup.config.min_segment_time,
        )


def start_retreat(
    frame: Frame, state: SupervisorState, setup: Setup
) -> tuple[SupervisorState, Phase]:
    """Starts the markers' way straight back from the faces, at push
    height (rising while a fingertip still touches the face drags the
    box)."""
    config = setup.config
    for arm in state.arms:
        _move(
            state,
            arm,
            frame=frame,
            setup=setup,
            behind=config.fingertip_radius + config.retreat,
            height=setup.models.push_height,
            speed=config.approach_speed,
            start=arm.pd,
        )
    return state, Phase.RETREAT


def back_off_and_replan(
    frame: Frame, state: SupervisorState, setup: Setup
) -> Phase:
    """Backs the fingertips off the faces from where the markers are seen
    (``frame``'s box: where the retreat's waypoints are taken from) and
    has the retreat plan again (``replan``): RETREAT."""
    for p, arm in zip(frame.p_ClT, state.arms, strict=True):
        arm.pd = np.asarray(p, float).copy()
        arm.vd = np.zeros(3)
    state.replan = True
    _, phase = start_retreat(frame, state, setup)
    return phase


def retreat_step(
    frame: Frame, state: SupervisorState, setup: Setup
) -> tuple[SupervisorState, Phase]:
    """RETREAT: once back, DONE; after a turn, WAIT to plan the push; on
    the way back into the box's view (``park.view``), WAIT as soon as both
    images show the box; after
    a stalled push that made progress (``made_progress``) and left an
    error another move can take (``worth_another_move``), WAIT to plan
    again from the new image (turn, push, re-plan); else FAILED."""
    if state.regaining and frame.stereo_box_ok:
        # Back in view of the box (park.view): plan from here.
        state = state.copy()
        state.regaining = state.replan = False
        hold_here(frame, state, setup)
        return state, Phase.WAIT
    if not segments_done(state, margin=0.0):
        return state, Phase.RETREAT
    state = state.copy()
    if state.replan:  # After a move of the camera or out of view.
        state.replan = state.regaining = False
        return state, Phase.WAIT
    if state.turning:
        state.turning = False
        state.turned = True
        state.reset_stall()
        state.settle = 0.0
        return state, Phase.WAIT
    if state.stalled:
        if made_progress(state) and worth_another_move(frame, setup):
            state.reset_stall()
            state.settle = 0.0
            return state, Phase.WAIT
        if near_enough(frame, setup):
            state.outcome = Outcome.NEAREST
            return state, Phase.DONE
        if state.arms_near:
            state.outcome = Outcome.ARMS_TOO_NEAR
        elif state.overdue:
            state.outcome = Outcome.PUSH_OVERDUE
        else:
            state.outcome = Outcome.PUSH_STALLED
        return state, Phase.FAILED
    state.outcome = Outcome.PARKED
    return state, Phase.DONE
