"""Where the arms' home stands in the current image, for the planner (the
target image's pixels mapped through the target transfer ``H_CT``, as
``phases.target_in_view`` maps the goal)."""

import numpy as np

from push_servo.park.phases import SupervisorState
from push_servo.pushing.polar_state import apply_homography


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


def home_markers_in_target(*, markers, transfer) -> np.ndarray:
    """The markers ``(2, 2)`` seen in the current image, as
    ``home_markers`` keeps them: in the target image (through the inverse
    of the target transfer ``H_CT``; the inverse of
    ``home_markers_in_view``)."""
    markers = np.asarray(markers, float).reshape(2, 2)
    if transfer is None:
        return markers
    return apply_homography(H=np.linalg.inv(transfer), p=markers)
