"""One supervisor update: the bookkeeping and the current phase's step.

``advance`` is what ``PushSupervisor`` calls once per camera frame. It
keeps the phase clock (which runs only while the features the phase needs
are seen, ``features_seen``: when one is lost the arms hold still and the
phase waits, P2 sec. V), follows a
zoom of the cameras, gives up in WAIT when the features are never seen
and in any phase when they stay lost for ``features_lost_timeout``,
answers a move of the camera (``park.camera_move``; no plan until the
goal is measured in the new view), backs the arms out
of the view of a box they hide (``park.view``), lets the approach
go on from where the box was last seen while an arm hides it
(``box_as_last_seen``), lets an arm that closes in on the other wait on
the way between contacts (``park.give_way``), and calls the step
of the current phase from ``STEPS``. Every hand-over
is checked against ``phases.TRANSITIONS``.
"""

import dataclasses as dc

import numpy as np

from push_servo.park.approach import (
    box_last_seen,
    move_step,
    plane_of,
    retreat_step,
    wait_step,
)
from push_servo.park.camera_move import follow_camera_move
from push_servo.park.edge_guard import keep_in_view
from push_servo.park.frame import Frame
from push_servo.park.give_way import give_way
from push_servo.park.phases import (
    MOVES,
    TERMINAL,
    TRANSITIONS,
    Outcome,
    Phase,
    Setup,
    SupervisorState,
)
from push_servo.park.push_phase import push_step
from push_servo.park.still_box import refit_plane, track_still_box
from push_servo.park.top_plane import plane_after_zoom, zoom_depth_scale
from push_servo.park.turn_phase import turn_step
from push_servo.park.view import regain_view


def _stay(frame: Frame, state: SupervisorState, setup: Setup):
    return state, state.phase


STEPS = {
    Phase.WAIT: wait_step,
    Phase.LIFT: move_step,
    Phase.ABOVE: move_step,
    Phase.DOWN: move_step,
    Phase.CONTACT: move_step,
    Phase.TURN: turn_step,
    Phase.PUSH: push_step,
    Phase.RETREAT: retreat_step,
    Phase.DONE: _stay,
    Phase.FAILED: _stay,
}
"""The step function of each phase, ``step(frame, state, setup)``."""


def follow_zoom(state: SupervisorState, *, zoom: float) -> None:
    """Re-expresses the stored 3-D points after a zoom of both cameras.

    The waypoints, the desired points and the top plane are mapped as the
    nominal reconstruction of the same table changes with the zoom
    (``top_plane.zoom_depth_scale``), so that they stay where they were on
    the table; ``k`` is the change of the target transfer's scale since
    the plane was fitted. ``advance`` calls it only while the transfer is
    a zoom's (``Frame.zoom_only``): after a move of the head it is the
    table plane's homography, whose scale is not a zoom (a zoom after a
    head move is then not followed).
    """
    if state.plane_scale <= 0.0:
        return  # No plan (nor plane) yet.
    k = zoom / state.plane_scale
    if abs(k - 1.0) <= 1e-4:
        return
    S = zoom_depth_scale(k=k)
    for arm in state.arms:
        arm.p0, arm.p1 = arm.p0 * S, arm.p1 * S
        arm.pd, arm.vd = arm.pd * S, arm.vd * S
        arm.view_p, arm.seen_p = arm.view_p * S, arm.seen_p * S
    plane = plane_after_zoom(plane=plane_of(state), k=k)
    state.plane_n, state.plane_d = plane.n, plane.d
    state.plane_scale = zoom


def features_seen(frame: Frame, phase: Phase) -> bool:
    """Whether the frame shows what the phase needs: both markers' points
    always (the arms are servoed on them; a stereo or a monocular fix,
    ``StereoVisualSpace``); the box in both images
    for a plan (WAIT fits the top plane), none in RETREAT (the markers
    move straight back along segments set at its start), else in the left
    image (P1's law is monocular)."""
    if phase == Phase.WAIT:
        return frame.stereo_box_ok
    if phase == Phase.RETREAT:
        return all(frame.markers_valid)
    return frame.features_ok


def box_as_last_seen(frame: Frame, state: SupervisorState) -> Frame:
    """The frame with the box where it was last seen in both images, when
    an arm hides it during the approach (``MOVES``: nothing touches the
    box, so it has not moved; in LIFT and ABOVE, the long moves over it,
    an arm hides it most often, wide seed 1001; a zoom since is carried
    by the target transfer, ``approach.box_last_seen``). Other frames are
    returned as they are."""
    if (
        state.phase not in MOVES
        or frame.stereo_box_ok
        or not all(frame.markers_valid)
        or not np.all(np.isfinite(state.seen_corners))
    ):
        return frame
    return box_last_seen(frame, state)


def advance(
    frame: Frame, state: SupervisorState, setup: Setup
) -> SupervisorState:
    """The supervisor's state after the update at ``frame.t``."""
    state = state.copy()
    config = setup.config
    seen = frame
    frame = box_as_last_seen(frame, state)
    if seen.transfer_fresh:
        state.goal_stale = False  # Measured in this view.
    ok = features_seen(frame, state.phase) and not (
        state.phase == Phase.WAIT and state.goal_stale
    )
    dt = frame.t - state.t_last
    if state.enabled:
        state.clock += dt
    state.t_last = frame.t
    state.enabled = ok
    phase = state.phase
    if phase != Phase.WAIT and frame.zoom_only:
        follow_zoom(state, zoom=frame.zoom)
    first = state.moves == 0
    never_seen = phase == Phase.WAIT and first
    state.lost_time = 0.0 if ok else state.lost_time + dt
    state.unseen_time = (
        0.0 if all(seen.seen_markers) else state.unseen_time + dt
    )
    if never_seen and not ok and frame.t > config.wait_timeout:
        phase = Phase.FAILED
        state.outcome = Outcome.NOT_SEEN
    elif (
        not never_seen
        and phase not in TERMINAL
        and state.lost_time > config.features_lost_timeout
    ):
        phase = Phase.FAILED  # The arms already hold still.
        state.outcome = (
            Outcome.GOAL_LOST if state.goal_stale else Outcome.FEATURES_LOST
        )
    elif phase not in TERMINAL and (
        (regained := regain_view(seen, state, setup)) is not None
    ):
        return dc.replace(state, phase=regained)
    elif ok and phase not in TERMINAL:
        moved = follow_camera_move(seen, state, setup)
        if moved is not None:
            return dc.replace(state, phase=moved)
        track_still_box(seen, state)
        refit_plane(seen, state, rig=setup.models.rig)
        keep_in_view(seen, state, setup)
        blocked = give_way(frame, state, setup)
        if blocked is not None:
            return dc.replace(state, phase=blocked)
        state, phase = STEPS[phase](frame, state, setup)
        if phase != state.phase and phase not in TRANSITIONS[state.phase]:
            raise RuntimeError(
                f"the {state.phase.name} step handed over to {phase.name}, "
                "which phases.TRANSITIONS does not allow"
            )
    if phase != state.phase:
        state.giving_way = -1  # New segments: each arm may give way again.
    return dc.replace(state, phase=phase)
