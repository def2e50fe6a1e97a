"""Where the goal and the arms' home stand in the current image, for the
planner and the push (the target image's pixels mapped through the target
transfer ``H_CT``, ``phases.target_in_view``)."""

import numpy as np

from push_servo.park.phases import (
    SupervisorModels,
    SupervisorState,
    target_in_view,
)
from push_servo.pushing.box_rotation import turned_corners
from push_servo.pushing.polar_state import apply_homography, object_homography


def home_markers_in_view(*, state: SupervisorState, transfer) -> np.ndarray:
    """Where the arms' markers stood at the first plan (``home_markers``,
    target image) in the current image ``(2, 2)``: the planner's sides of
    the arms. After a move the markers stand beside the box, after a
    turn on opposite faces of it (wide seed 1015: their mean 21 px from
    the box's centre, beside it, where at home it was 105 px towards the
    arms), so the current markers no longer tell where the arms are."""
    markers = np.asarray(state.home_markers, float).reshape(2, 2)
    if transfer is None:
        return markers
    return apply_homography(H=transfer, p=markers)


def push_target(*, models: SupervisorModels, transfer, turn) -> np.ndarray:
    """The target the push is made towards ``(4, 2)``: the goal in the
    current image (``target_in_view``), turned in place about its centre
    by ``turn`` (rad, object frame; ``park.position_first``)."""
    corners = target_in_view(models=models, transfer=transfer)
    if turn == 0.0:
        return corners
    size = models.box_size
    H_T = object_homography(corners=corners, size=size)
    return turned_corners(H_IO=H_T, size=size, angle=turn)
