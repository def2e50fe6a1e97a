"""A move of the stereo head during the task, seen from the images.

The box moves at most a few pixels per camera frame (``max_push_speed_px``
is 40 px/s, 1.6 px at 25 Hz; a turn at 8 deg/s moves a corner 200 px from
the centre by 1.1 px), and while a feature is lost the arms hold still, so
the box stays where it was. When the box's top corners and both markers
all jump by more than ``CAMERA_JUMP_PX`` between two frames (the markers
alone while an arm hides the box), the camera moved (a zoom, which the
target transfer measures, is told apart by its change of scale).
Everything the supervisor keeps in the nominal 3-D frame of the left
camera (the top plane, the waypoints, the desired points) is then stale:

- without fiducials the goal is only defined in the old image: the arms
  hold where they are and the episode ends, "camera moved: goal no longer
  defined" (parking in the old image would park the box elsewhere on the
  table);
- with fiducials the target transfer carries the goal into the new view
  (``phases.target_in_view``) once it is measured there: a plan waits
  for that, and the episode ends "goal lost" when the fiducials are not
  seen in ``features_lost_timeout`` (wide seed 1007: one left the view
  with the move, and the stale goal had every move refused). The
  supervisor re-fits the top
  plane, holds each desired point where its marker is seen now, backs the
  fingertips off the faces if they touch the box (TURN, PUSH; before,
  they hold) and plans again from the new image (WAIT), backing the arms
  out of the box's view first if they hide it (``park.view``: the points
  the last plan saw the box from are carried into the new view).

P2 sec. III-F shows the stereo servo recovering from such a change of the
extrinsics; this is the same recovery carried into parking.
"""

import numpy as np

from push_servo.park.approach import back_off_and_replan, hold_here
from push_servo.park.frame import Frame
from push_servo.park.phases import (
    TERMINAL,
    TOUCHING,
    Outcome,
    Phase,
    Setup,
    SupervisorState,
)
from push_servo.park.top_plane import fit_top_plane

CAMERA_JUMP_PX = 15.0
"""The jump (px) of every box corner and marker in one frame that only a
move of the camera explains (the module note)."""


def camera_jumped(*, corners_then, corners_now, jump_px=CAMERA_JUMP_PX):
    """Whether every point (box corners, markers; (n, 2)) moved by more
    than ``jump_px`` (px)."""
    then = np.asarray(corners_then, float).reshape(-1, 2)
    now = np.asarray(corners_now, float).reshape(-1, 2)
    if not (np.all(np.isfinite(then)) and np.all(np.isfinite(now))):
        return False
    return bool(np.all(np.linalg.norm(now - then, axis=1) > jump_px))


def explained_by_zoom(*, corners_then, corners_now, scale, centre) -> bool:
    """Whether the corners' jump is a zoom by ``scale`` about the (nominal)
    principal point ``centre``, to within ``CAMERA_JUMP_PX``."""
    then = np.asarray(corners_then, float).reshape(-1, 2)
    now = np.asarray(corners_now, float).reshape(-1, 2)
    zoomed = centre + scale * (then - centre)
    return bool(np.all(np.linalg.norm(now - zoomed, axis=1) < CAMERA_JUMP_PX))


def follow_camera_move(
    frame: Frame, state: SupervisorState, setup: Setup
) -> Phase | None:
    """Checks the frame against the last one with both markers seen and
    answers a move of the camera (module note): the new phase, or None
    when the camera did not move. ``frame`` is the frame as seen (not
    ``steps.box_as_last_seen``'s: corners filled in from memory cannot
    jump). The markers are compared, and the box's left corners too when
    both frames show the box; while an arm hides the box the markers alone
    tell (wide seed 1005: the head moved while an arm hid the box in
    ABOVE, the move went unseen and the arms drove at stale waypoints
    into the box). Updates what is remembered of the last frames seen (the
    box's corners and the transfer only from frames that show it, the
    right image's corners only from one that shows it there too).

    Between two such frames the box has not moved by more than it moves in
    one frame, nor a marker by more than an approach moves it (0.15 m/s,
    6 mm at 25 Hz): while a marker is lost the arms hold still (the phase
    clock stops), so a jump across a loss is still a jump.
    """
    if not all(frame.markers_valid):
        return None
    box_now = bool(frame.box_valid[0])
    then, now = [state.seen_markers], [frame.markers]
    if box_now and state.box_seen_last:
        then.append(state.seen_corners)
        now.append(frame.corners_left)
    then, now = np.vstack(then), np.vstack(now)
    zoom_then = state.seen_zoom
    seen_p = [arm.seen_p.copy() for arm in state.arms]
    for p, arm in zip(frame.p_ClT, state.arms, strict=True):
        arm.seen_p = np.asarray(p, float).copy()
    state.seen_markers = np.asarray(frame.markers, float).copy()
    state.seen_zoom = frame.zoom
    state.box_seen_last = box_now
    if box_now:
        state.seen_corners = np.asarray(frame.corners_left, float).copy()
        state.seen_transfer = (
            np.eye(3) if frame.transfer is None else np.array(frame.transfer)
        )
    if frame.stereo_box_ok:
        state.seen_corners_right = np.array(frame.corners_right, float)
    phase = state.phase
    if phase == Phase.WAIT and state.moves == 0 or phase in TERMINAL:
        return None  # Nothing planned from the old view yet, or over.
    if not camera_jumped(corners_then=then, corners_now=now):
        return None
    if zoom_then > 0.0 and explained_by_zoom(
        corners_then=then,
        corners_now=now,
        scale=frame.zoom / zoom_then,
        centre=setup.models.rig.K_l[:2, 2],
    ):
        return None  # A zoom: ``steps.follow_zoom`` carries it.
    state.camera_moves += 1
    # Where each marker saw the box from, as seen from the new view: its
    # offset from the marker is kept (the arms did not move; a turn of
    # the head of a few degrees turns the offset by as much).
    for then_p, arm in zip(seen_p, state.arms, strict=True):
        arm.view_p = arm.seen_p + (arm.view_p - then_p)
    if frame.transfer is None:
        hold_here(frame, state, setup)
        state.outcome = Outcome.CAMERA_MOVED
        return Phase.FAILED
    # This frame's transfer was measured in the old view: no plan until
    # one is measured in the new (``steps.advance``).
    state.goal_stale = True
    if frame.stereo_box_ok:  # Else WAIT fits it again before the plan.
        plane, _ = fit_top_plane(
            rig=setup.models.rig,
            corners_left=frame.corners_left,
            corners_right=frame.corners_right,
        )
        state.plane_n, state.plane_d = plane.n, plane.d
        state.plane_scale = frame.zoom
    state.turning = False
    state.turned = False
    state.reset_stall()
    state.settle = 0.0
    if phase not in TOUCHING:
        # Not touching the box: hold where the markers are seen and plan
        # again (a retreat would take the fingertips down to push height).
        hold_here(frame, state, setup)
        return Phase.WAIT
    # Back off the faces from where the markers are seen, then plan again.
    return back_off_and_replan(frame, state, setup)
