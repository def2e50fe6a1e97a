"""Whether the box stands at its goal's position, from the image alone.

The box's top face and the goal's lie on the same plane, and the top
face's homography ``H_IO`` maps that plane's metric coordinates (the
nominal box size) into the image. The goal's corners taken back through
it give the goal's centre in the box's own frame: a distance in metres
with no calibration, for any camera (``rho`` in pixels is not: 2 px is
2.6-9.4 mm over the wide heads).
"""

import math

import numpy as np

from push_servo.pushing.pushing_points import image_to_object

AT_GOAL_M = 0.006
"""The box is at its goal's position when its centre is this near the
goal's in the top face's metric coordinates (``goal_offset_m``): what is
left is the heading, which a turn in place takes (the campaign parks
within 1 cm; a couple's small turn moves the centre by a millimetre or
two). Shipped seed 6171's push stood 2.7 mm off with the heading 2.6
deg off (the law's v at 0: alpha 95 deg) until it was overdue; with the
final turn it ends 1.6 mm / -0.22 deg."""

TOLERANCE_M, TOLERANCE_DEG = 0.01, 2.0
"""The task's tolerance on the box's position and heading (the
campaign scores against it, ``campaign.SUCCESS_POSITION_M`` and
``SUCCESS_YAW_DEG``). A box within it in the image, with no move
predicted to bring it nearer, is left there (``planner.NO_PROGRESS``)."""


def within_tolerance(*, H_IO, target_corners, heading) -> bool:
    """Whether the box stands within the task's tolerance of its goal in
    the image: ``goal_offset_m`` under ``TOLERANCE_M`` and the heading
    error ``heading`` (rad) under ``TOLERANCE_DEG``."""
    offset = goal_offset_m(H_IO=H_IO, target_corners=target_corners)
    return offset < TOLERANCE_M and abs(math.degrees(heading)) < TOLERANCE_DEG


def goal_offset_m(*, H_IO, target_corners) -> float:
    """How far (m) the box's centre is from the goal's, measured in the
    box's top-face coordinates (its nominal size, through ``H_IO``; the
    goal's corners lie on the same plane): no calibration, any camera."""
    H_IO = np.asarray(H_IO, float)
    if not np.all(np.isfinite(H_IO)) or abs(np.linalg.det(H_IO)) < 1e-12:
        return math.inf  # No box in this frame.
    q = image_to_object(
        H_IO=H_IO, p=np.asarray(target_corners, float).reshape(4, 2)
    )
    return float(np.linalg.norm(np.mean(q, axis=0)))


def at_goal_position(*, H_IO, target_corners) -> bool:
    """Whether the box is within ``AT_GOAL_M`` of its goal's position."""
    return goal_offset_m(H_IO=H_IO, target_corners=target_corners) < AT_GOAL_M
