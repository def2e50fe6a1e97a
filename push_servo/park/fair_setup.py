"""Whether a drawn setup is a fair parking task (``setup_problem``).

Used by the ``wide`` campaign distribution (``park.wide_distribution``) to
redraw what the two arms cannot do or the cameras cannot see. A fair
setup: the box fits the table, keeps clear of the arms' bases
(``MIN_BOX_X``), lies between the arms (``STRADDLE``), is to be pushed
away from them (``AWAY_DEG``), and its face that looks most towards the
arms is within their reach (``REACH``) at the start and at the goal;
every view the episode will have (the head's pose before and after a
move, each zoom) sees the box top at the start and at the goal with room
for the approach, both markers at home and, with fiducials, the four
fiducials; and the box top and both markers pass the detectors' rules in
both images at t = 0, with the box at the start and at the goal. Ground
truth is read here: this is the bench drawing a task, not the controller.
"""

import math

import numpy as np

from push_servo.perception.projection import (
    inside_image,
    project_points,
    zoomed_K,
)
from push_servo.pushing.box_rotation import rotation_matrix
from push_servo.pushing.polar_state import canonical_corners
from push_servo.scene.scenario import Scenario
from push_servo.scene.stereo_head import (
    camera_configs,
    intrinsic_matrix,
    stereo_camera_poses,
)
from push_servo.scene.stereo_head_mount import head_pose_schedule

HOME_MARKERS = np.array([[0.42, 0.32, 0.325], [0.42, -0.32, 0.325]])
"""The markers at the shipped home posture (scenario._default_arms). The
fingertips are then 0.25 m above the table, above the tallest box."""
FIDUCIALS = np.array(
    [[1.0, 0.3], [1.0, -0.3], [0.8, 0.45], [0.8, -0.45]], float
)
"""The fiducials' centres on the table (fiducials/fiducials.sdf)."""
TABLE_X, TABLE_Y = (-0.35, 1.25), (-0.7, 0.7)
"""The table top's extent (table/table.sdf)."""
MIN_BOX_X = 0.15
"""No part of the box nearer the arms' bases (x = -0.15 m) than this: the
links' room at the home posture."""
STRADDLE = 0.05
"""The box reaches at least this far (m) to each side of the arms'
midline: two pushers on one face each take a point on their own side
(``park.arm_max_cross``), so a box wholly on one arm's side cannot be
pushed by both."""
AWAY_DEG = 60.0
"""Pushers push away from themselves: the way from the start to the goal
is within this of the way from the arms' bases' midpoint to the start."""
REACH = 0.78
"""The farthest fingertip point from an arm's base, horizontally (m):
the tool-down IK (``arm_ik``) solves to 0.81-0.82 m at every bearing and
at fingertip heights 0.025-0.125 m; the shipped goal needs 0.78."""
MIN_REACH = 0.53
"""The nearest (m): the tool-down IK fails nearer than 0.40-0.45 m at
fingertip heights 0.025-0.125 m (joint 4 folds to its 120 deg limit; -112
deg at 0.45 m), and the approach's DOWN waypoint stands the fingertip
radius and ``standoff`` (0.08 m) nearer the base than the face (wide seed
1009: its face 0.47 m out, the arm folded and the fingertip met the
table)."""


def footprint(*, size, pose) -> np.ndarray:
    """The box's four bottom corners on the table (4, 2) at ``pose`` =
    (x, y, yaw_deg)."""
    R = rotation_matrix(math.radians(pose[2]))
    return np.asarray(pose[:2], float) + canonical_corners(size=size) @ R.T


def _reach_problem(*, size, pose, bases) -> str:
    """Whether each arm reaches the half nearer to it of the box's face
    that looks most towards the arms (the face a push ends on), neither
    beyond ``REACH`` nor nearer than ``MIN_REACH``."""
    corners = footprint(size=size, pose=pose)
    centre = np.asarray(pose[:2], float)
    towards = np.mean(bases, axis=0) - centre
    faces = [(corners[i], corners[(i + 1) % 4]) for i in range(4)]
    a, b = max(faces, key=lambda f: (0.5 * (f[0] + f[1]) - centre) @ towards)
    for base in bases:
        near = min((a, b), key=lambda p: np.linalg.norm(p - base))
        point = 0.5 * (0.5 * (a + b) + near)
        distance = float(np.linalg.norm(point - base))
        if distance > REACH:
            return "the face towards the arms is out of their reach"
        if distance < MIN_REACH:
            return "the face towards the arms is too near their bases"
    return ""


def _points_in_view(*, scenario: Scenario, points, margin_px=20.0) -> str:
    """Whether every view the episode has sees ``points`` (N, 3)."""
    head = scenario.stereo_head
    X_WL, X_WR = stereo_camera_poses(config=head)
    X_LR = X_WL.inverse() @ X_WR
    schedule = head_pose_schedule(X_WH0=X_WL, moves=head.moves)
    scales = [1.0] + [z.focal_scale for z in head.zooms]
    left, _ = camera_configs(config=head)
    K = intrinsic_matrix(camera=left)
    size = (head.camera.width, head.camera.height)
    for _, X_WH in schedule:
        for X_WC in (X_WH, X_WH @ X_LR):
            for scale in scales:
                uv, depth = project_points(
                    K=zoomed_K(K=K, scale=scale), X_WC=X_WC, p_W=points
                )
                ok = inside_image(uv=uv, image_size=size, margin_px=margin_px)
                if not np.all(ok & (depth > 0.1)):
                    return "a feature out of view"
    return ""


def setup_problem(*, scenario: Scenario, detect: bool = True) -> str:
    """Why a drawn setup is not a fair task ("" when it is; module note).
    ``detect``: also apply the detectors' rules at t = 0 (the slow part)."""
    box = scenario.box
    bases = np.array([a.base_xy_yaw[:2] for a in scenario.arms], float)
    points = [HOME_MARKERS]
    move = np.subtract(box.goal[:2], box.start[:2])
    away = np.subtract(box.start[:2], np.mean(bases, axis=0))
    if np.linalg.norm(move) > 1e-6 and move @ away < math.cos(
        math.radians(AWAY_DEG)
    ) * np.linalg.norm(move) * np.linalg.norm(away):
        return "the goal is not away from the arms"
    for pose in (box.start, box.goal):
        corners = footprint(size=box.size, pose=pose)
        if not (
            np.all(corners[:, 0] > TABLE_X[0] + 0.05)
            and np.all(corners[:, 0] < TABLE_X[1] - 0.05)
            and np.all(np.abs(corners[:, 1]) < TABLE_Y[1] - 0.05)
        ):
            return "the box off the table"
        if np.any(corners[:, 0] < MIN_BOX_X):
            return "the box among the arms' links"
        mid = float(np.mean(bases[:, 1]))
        if not (
            corners[:, 1].min() < mid - STRADDLE
            and corners[:, 1].max() > mid + STRADDLE
        ):
            return "the box not between the arms"
        problem = _reach_problem(size=box.size, pose=pose, bases=bases)
        if problem:
            return problem
        if scenario.fiducials and np.any(
            _inside(points=FIDUCIALS, polygon=_grown(corners, 0.05))
        ):
            return "the box covers a fiducial"
        # The top with room for the approach around it.
        points.append(
            np.column_stack(
                [_grown(corners, 0.08), np.full(4, box.size[2] + 0.1)]
            )
        )
    if scenario.fiducials:
        points.append(np.column_stack([FIDUCIALS, np.zeros(4)]))
    problem = _points_in_view(scenario=scenario, points=np.vstack(points))
    if problem or not detect:
        return problem
    return detection_problem(scenario=scenario)


def detection_problem(*, scenario: Scenario) -> str:
    """Whether the box top and both markers, with the box at the goal and
    at the start and the arms at home, pass the detectors' rules in both
    images at t = 0 (the projected features' rules, which include a marker
    hidden by its own arm: from a steep head the flange hides it)."""
    from push_servo.park.diagram import box_at, projected_at_start

    for name, pose in (
        ("goal", scenario.box.goal),
        ("start", scenario.box.start),
    ):
        frames = projected_at_start(
            scenario=box_at(scenario=scenario, pose=pose),
            sides=("left", "right"),
        )
        for side, frame in frames.items():
            reasons = [frame.box_reason] + [
                r for _, r in frame.markers.values()
            ]
            if side == "left" and scenario.fiducials:
                reasons.append(frame.fiducials_reason)
            for reason in reasons:
                if reason:
                    return f"not seen at the {name} ({side}): {reason}"
    return ""


def _grown(corners, margin):
    """A convex polygon grown outwards by ``margin`` (about its centre)."""
    centre = corners.mean(axis=0)
    d = corners - centre
    r = np.linalg.norm(d, axis=1, keepdims=True)
    return centre + d * (r + margin * math.sqrt(2.0)) / r


def _inside(*, points, polygon) -> np.ndarray:
    """(N,) bool: points strictly inside a convex counter-clockwise or
    clockwise polygon."""
    points = np.atleast_2d(points)
    signs = []
    for i in range(len(polygon)):
        a, b = polygon[i], polygon[(i + 1) % len(polygon)]
        e, w = b - a, points - a
        signs.append(e[0] * w[:, 1] - e[1] * w[:, 0])
    signs = np.array(signs)
    return np.all(signs > 0, axis=0) | np.all(signs < 0, axis=0)
