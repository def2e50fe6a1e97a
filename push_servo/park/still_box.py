"""The box top's corners averaged over the frames it has stood still.

A plan fits the box's top plane (``top_plane.fit_top_plane``) from the
corners triangulated in both images, and every waypoint of the approach
stands on that plane. From a far head with a narrow baseline one frame's
depth is coarse: at 2.1 m with an 8 cm baseline and f = 826 px (wide seed
1007), 0.3 px of pixel noise puts the plane 2.0 cm (median) and 4.2 cm
(95 %) off at points 0.1 m outside the box top, where the fingertips come
down; the fingertip's underside is 3.9 cm above the table under that
0.117 m box, and 1007's touched the table in CONTACT at 488 N. The mean of
n frames' corners takes the noise down by sqrt(n): 1.2 cm (95 %) for 12
frames, 0.8 cm for 25.

``track_still_box`` keeps that mean (``perception.still_mean``) while
every corner stays within its ``STILL_PX`` of it in both images, and
starts again from the frame when one does not (the box pushed, turned or
knocked, the camera moved or zoomed). The plan fits the
plane to the mean, and while the arms move round the box (LIFT, ABOVE,
DOWN: nothing touches it) the plane is fitted again each frame, so that
each approach segment starts from the mean of all the frames so far
(``refit_plane``).
"""

import numpy as np

from push_servo.park.frame import Frame
from push_servo.park.phases import Phase, SupervisorState
from push_servo.park.top_plane import Plane, fit_top_plane
from push_servo.perception.still_mean import still_mean

REFIT_PHASES = (Phase.LIFT, Phase.ABOVE, Phase.DOWN)
"""The phases in which the plane follows the mean."""


def track_still_box(frame: Frame, state: SupervisorState) -> None:
    """Adds the frame's corners to the still box's mean when both images
    show the box (module note)."""
    if not frame.stereo_box_ok:
        return
    points = np.vstack(
        [
            np.asarray(frame.corners_left, float).reshape(4, 2),
            np.asarray(frame.corners_right, float).reshape(4, 2),
        ]
    )
    mean, state.still_count = still_mean(
        current=points,
        mean=np.vstack([state.still_left, state.still_right]),
        count=int(state.still_count),
    )
    state.still_left, state.still_right = mean[:4], mean[4:]


def still_plane(*, rig, frame: Frame, state: SupervisorState) -> Plane:
    """The top plane fitted to the still box's mean corners, or to the
    frame's when there is no mean."""
    if state.still_count > 0:
        left, right = state.still_left, state.still_right
    else:
        left, right = frame.corners_left, frame.corners_right
    plane, _ = fit_top_plane(rig=rig, corners_left=left, corners_right=right)
    return plane


def refit_plane(frame: Frame, state: SupervisorState, *, rig) -> None:
    """The plane fitted again to the mean in ``REFIT_PHASES``, once a plan
    has fitted one and the mean has grown since (module note)."""
    if (
        state.phase not in REFIT_PHASES
        or state.plane_scale <= 0.0
        or state.still_count < 2
        or not frame.stereo_box_ok
    ):
        return
    plane = still_plane(rig=rig, frame=frame, state=state)
    state.plane_n, state.plane_d = plane.n, plane.d
    state.plane_scale = frame.zoom
