"""The planner's building blocks (``park.planner``, ``park.position_first``):
the push from an image, a rollout's verdict and the turn to the goal's
heading."""

import numpy as np

from push_servo.park.arms_side import arms_side_predicate
from push_servo.pushing.box_rotation import turn_to_zero
from push_servo.pushing.push_direction import choose_push_direction
from push_servo.pushing.push_prediction import (
    choose_predicted_direction,
    predicted_error,
)

TURN_SEARCH_DEG, TURN_SEARCH_STEP = 90, 15
"""The largest turn in place the planner tries and its steps (deg, either
sense): ``planner.search_turn``, ``position_first``."""


def push_move(
    *, corners, H_IO, target_corners, p_arms, config, rules, within_reach
):
    """The push of the planner's steps 1-2 from ``corners`` towards
    ``target_corners``: ``(choice, predicted)`` (``choose_push_direction``
    among the directions whose pushed face looks at the arms, and the
    rollout's choice ``choose_predicted_direction``, None when no rollout
    ran), or None when no direction is pushable."""
    choice = choose_push_direction(
        corners=corners,
        target_corners=target_corners,
        reachable=arms_side_predicate(
            H_IO=H_IO,
            p_arms=p_arms,
            cone_deg=config.arm_side_cone_deg,
            max_cross=config.arm_max_cross or None,
            within_reach=within_reach,
        ),
        **rules,
    )
    if not choice.feasible or choice.pushing is None:
        return None
    predicted = choose_predicted_direction(
        choice=choice,
        corners=corners,
        target_corners=target_corners,
        lever=config.omega_lever,
        reference=config.reference,
        **rules,
    )
    return choice, predicted


def verdict_error(verdict) -> float:
    """``predicted_error`` of a verdict ``[converges, m, deg, s]``."""
    return predicted_error(position_error=verdict[1], yaw_error_deg=verdict[2])


def verdict_of(prediction) -> np.ndarray:
    """A rollout's ``PushPrediction`` as a verdict ``[converges, position
    error (m), yaw error (deg), time (s)]``."""
    return np.array(
        [
            float(prediction.converges),
            prediction.position_error,
            prediction.yaw_error_deg,
            prediction.time,
        ]
    )


def goal_heading_turn(*, H_IO, target, size) -> float:
    """The turn in place (rad, signed, object frame) that gives the box
    the heading of ``target`` (``turn_to_zero`` of ``phi_bar``)."""
    angle, _ = turn_to_zero(
        H_IO=H_IO,
        target_corners=target,
        size=size,
        y_obj=np.array([0.0, 1.0]),
        component=2,
    )
    return angle
