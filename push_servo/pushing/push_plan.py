"""Two pushes where one cannot park the box: an intermediate pose.

One forward-only push turns the box by at most its travel over the lever
arm of the pushers (``|omega| <= v / r``), so a large heading change close
to the goal is out of reach of one push from one face
(``push_prediction``). Two pushes reach further: the first takes the box
to an intermediate pose beside the line to the goal with more than the
whole turn done, the second pushes another face (after the box has turned,
a face that was out of the arms' reach can look towards them) and takes it
to the goal.

``plan_two_pushes`` searches a small grid of intermediate poses, in the
metric frame of the box as it is now (no calibration: the same frame as
``predict_push``), and returns the first for which the rollout of the
second push, from where the rollout of the first ends, parks the box.
Both pushes use the planner of one push (``choose_push_direction`` for the
direction and points, ``choose_predicted_direction`` for the rollouts), so
the arms' side and the pushability rules are the same.

This is our addition: P1 plans one push.
"""

import dataclasses
import itertools
from collections.abc import Callable

import numpy as np

from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.polar_state import object_homography
from push_servo.pushing.push_direction import choose_push_direction
from push_servo.pushing.push_prediction import (
    PredictedChoice,
    choose_predicted_direction,
    corners_at,
    goal_in_current_frame,
)

# The grid (see plan_two_pushes): how much of the turn the first push
# makes, how far along the line to the goal and how far beside it (m) the
# intermediate pose lies.
TURN_FRACTIONS = (1.3, 1.0)
ALONG_FRACTIONS = (0.6, 0.4, 0.8)
LATERAL_M = (0.15, -0.15, 0.1, -0.1, 0.05, -0.05)


@dataclasses.dataclass
class TwoPushPlan:
    """Result of ``plan_two_pushes`` (poses in the frame of the box now)."""

    intermediate_pose: np.ndarray
    """``(x, y, yaw)`` the first push aims at (m, rad)."""
    intermediate_corners: np.ndarray
    """``(4, 2)``: the box at the intermediate pose, in the current image."""
    first: PredictedChoice
    """The first push (direction, points, rollout towards the pose)."""
    second: PredictedChoice
    """The second push from where the first is predicted to end."""
    tried: int
    """Intermediate poses tried."""


def plan_two_pushes(
    *,
    corners,
    target_corners,
    size,
    mu,
    delta_gamma,
    max_lever,
    gains: PolarGains,
    reachable: Callable[[np.ndarray], Callable[..., bool] | None],
    lever="lateral",
    reference="centre",
    max_tries_per_push=4,
    turn_fractions=TURN_FRACTIONS,
    along_fractions=ALONG_FRACTIONS,
    lateral_m=LATERAL_M,
) -> TwoPushPlan | None:
    """The first intermediate pose of the grid from which two pushes park.

    The intermediate pose is ``g`` of the way from the box to the goal,
    ``l`` metres beside that line and turned by ``f`` times the heading
    change, for ``f`` in ``turn_fractions``, ``g`` in ``along_fractions``
    and ``l`` in ``lateral_m`` (in that order; the module's grid by
    default).

    Args:
        corners: ``(4, 2)`` current ordered corners (pixels).
        target_corners: ``(4, 2)`` corners of the goal in the current image.
        size: the box's nominal top-face size (m).
        mu, delta_gamma, max_lever: the pushing-point rules
            (``choose_push_direction``).
        gains: P1's gains.
        reachable: ``H_IO -> predicate`` of the directions the arms can
            push when the box is imaged by ``H_IO`` (as
            ``choose_push_direction``'s ``reachable``), or None for all.
        lever, reference: as ``predict_push``.
        max_tries_per_push: directions rolled out per push.
    """
    corners = np.asarray(corners, float).reshape(4, 2)
    target_corners = np.asarray(target_corners, float).reshape(4, 2)
    H_0 = object_homography(corners=corners, size=size)
    goal = goal_in_current_frame(
        corners=corners, target_corners=target_corners, size=size
    )
    chord = goal[:2]
    length = float(np.linalg.norm(chord))
    if length <= 0.0:
        return None
    beside = np.array([-chord[1], chord[0]]) / length
    rules = dict(
        size=size,
        mu=mu,
        delta_gamma=delta_gamma,
        max_lever=max_lever,
        gains=gains,
    )

    def push(*, from_corners, to_corners):
        H = object_homography(corners=from_corners, size=size)
        choice = choose_push_direction(
            corners=from_corners,
            target_corners=to_corners,
            reachable=reachable(H),
            **rules,
        )
        return choose_predicted_direction(
            choice=choice,
            corners=from_corners,
            target_corners=to_corners,
            lever=lever,
            reference=reference,
            max_tries=max_tries_per_push,
            **rules,
        )

    tried = 0
    for f, g, lateral in itertools.product(
        turn_fractions, along_fractions, lateral_m
    ):
        tried += 1
        pose = np.array(
            [*(g * chord + lateral * beside), f * goal[2]], dtype=float
        )
        c_I = corners_at(H_IO=H_0, size=size, pose=pose)
        first = push(from_corners=corners, to_corners=c_I)
        if first is None:
            continue
        end = first.prediction.final_pose
        c_E = corners_at(H_IO=H_0, size=size, pose=end)
        second = push(from_corners=c_E, to_corners=target_corners)
        if second is not None and second.prediction.converges:
            return TwoPushPlan(
                intermediate_pose=pose,
                intermediate_corners=c_I,
                first=first,
                second=second,
                tried=tried,
            )
    return None
