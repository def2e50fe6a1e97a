"""Regaining the view of a box that the arms themselves hide.

While a feature is lost the arms hold still (P2 sec. V), which is right
for a short loss with a cause of its own (an occluder, a zoom). But when
both markers are seen and the box is not, the arms are what hides it, and
holding still keeps it hidden until ``features_lost_timeout`` ends the
episode (wide seeds 1001 and 1008 in a turn; 1005 and 1007 in the plan
after a move of the camera, where the held arms stood over the box). So:

- in ``TURN`` or ``PUSH``, once the box or a marker has been hidden for
  ``VIEW_WAIT_S`` while the rest is seen (the arms or the box hide it:
  wide seeds 1005, 1008 and 1016 held until features-lost), the
  fingertips back off the faces (``RETREAT``), a hidden marker on the
  arm's own motion (``StereoVisualSpace``'s blind fix,
  ``controller.max_blind_time``), and the supervisor plans again;
- in ``WAIT`` (a plan after the first), each marker goes straight back to
  ``view_p``, where it stood when the current move was planned: both
  images showed the box from there (``RETREAT``, then ``WAIT`` again as
  soon as both images show the box). Standing there already and still
  hidden, the features-lost watchdog names the outcome.

Under a panel that hides everything the arms still hold (P2 sec. V).
Nothing here needs more than the images and the markers' own 3-D points;
a move of the camera re-expresses ``view_p`` (``park.camera_move``).
"""

import numpy as np

from push_servo.park.approach import back_off_and_replan, box_last_seen
from push_servo.park.frame import Frame
from push_servo.park.motion import start_segment
from push_servo.park.phases import (
    TOUCHING,
    Phase,
    Setup,
    SupervisorState,
)

VIEW_WAIT_S = 0.5
"""How long (s) a touching phase waits for a box hidden by the arms to
reappear before it backs off: 12 frames at 25 Hz, longer than the one
or two frames a detection drops on its own, far shorter than
``features_lost_timeout``."""


def hidden_by_arms(frame: Frame, phase: Phase) -> bool:
    """Whether the box is missing from an image the phase needs while
    both markers are seen (in WAIT both images, else the left)."""
    if not (all(frame.seen_markers) and all(frame.markers_valid)):
        return False
    if phase == Phase.WAIT:
        return not frame.stereo_box_ok
    return not frame.box_valid[0]


def hidden_in_touch(frame: Frame) -> bool:
    """Whether, in TURN or PUSH, the box (left) or a marker is hidden while
    something of them is still seen and both markers' points are known
    (a hidden one predicted, the blind fix): the arms or the box hide it,
    not a panel over everything."""
    seen = frame.seen_markers
    return (
        all(frame.markers_valid)
        and (frame.box_valid[0] or any(seen))
        and not (frame.box_valid[0] and all(seen))
    )


def regain_view(
    frame: Frame, state: SupervisorState, setup: Setup
) -> Phase | None:
    """The phase that takes the arms out of the box's view (module note),
    or None when there is nothing to do. Updates ``state``."""
    phase = state.phase
    if phase in TOUCHING:
        hidden_for = max(state.lost_time, state.unseen_time)
        if not (hidden_in_touch(frame) and hidden_for >= VIEW_WAIT_S):
            return None
        state.turning = state.turned = False
        state.reset_stall()
        state.settle = 0.0
        # The box has not moved since it was last seen: the arms held.
        return back_off_and_replan(box_last_seen(frame, state), state, setup)
    if phase != Phase.WAIT or state.moves == 0:
        return None
    if not hidden_by_arms(frame, phase):
        return None
    far = max(
        float(np.linalg.norm(np.asarray(p) - arm.view_p))
        for p, arm in zip(frame.p_ClT, state.arms, strict=True)
    )
    if far <= setup.config.approach_tolerance:
        return None  # Back where the plan saw the box: the watchdog.
    for p, arm in zip(frame.p_ClT, state.arms, strict=True):
        start_segment(
            arm,
            start=np.asarray(p, float),
            end=arm.view_p.copy(),
            clock=state.clock,
            speed=setup.config.approach_speed,
            min_time=setup.config.min_segment_time,
        )
    state.replan = state.regaining = True
    return Phase.RETREAT
