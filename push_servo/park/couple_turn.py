"""The planner's turns in place (``pushing.box_rotation``'s couple):
``couple_turn``, the turn by a given angle with contacts the arms reach,
and ``plan_turn``, the turn first that step 3 of ``planner.plan`` asks
for (turn to face the goal, or to the goal heading)."""

import dataclasses as dc
import math

import numpy as np

from push_servo.park.arms_side import WithinReach
from push_servo.pushing.box_rotation import (
    couple_contacts,
    rotated_point,
    turn_to_zero,
)
from push_servo.pushing.pushing_points import object_to_image
from push_servo.scene.scenario import ParkConfig

_TURN_COMPONENT = {"facing_goal": 1, "goal_heading": 2}
"""Which polar-state angle ``turn_to`` brings to zero (alpha or phi)."""

COUPLE_SHIFTS = (0.0, 0.25, 0.5)
"""Where ``couple_turn`` tries the middle contact: moved from the middle
of its face towards the arms by these fractions of the couple's lever
(the lever left is ``1 - shift`` of it)."""


@dc.dataclass(frozen=True)
class TurnPlan:
    """Turn the box in place with a couple before pushing.

    ``points`` and ``inward``: each arm's contact point and push direction
    (object coordinates, in the supervisor's arm order). ``sense``: +1
    counter-clockwise (object frame), -1 clockwise. ``angle``: how far
    (rad, > 0).
    """

    points: np.ndarray
    inward: np.ndarray
    sense: int
    angle: float


def couple_turn(
    *,
    H_IO,
    size,
    p_arms,
    angle: float,
    config: ParkConfig,
    within_reach: WithinReach | None = None,
) -> TurnPlan | None:
    """The turn in place by ``angle`` (rad, signed, object frame) with the
    couple of ``box_rotation.couple_contacts``; None when no pair of faces
    looks at the two arms, or (with ``within_reach``) when an arm does not
    reach its contact at the start, half-way or at the end of the turn.

    The middle contact is tried at the middle of its face, then moved
    towards the arms by the fractions ``COUPLE_SHIFTS`` of the couple's
    lever (``couple_contacts``' ``shift``); the first couple the arms
    reach is taken. The middle of a far side face can lie beyond an
    arm's reach where a point nearer the arms does not (wide seed 1005,
    9 mm from its goal with the heading 4.7 deg off: the middle of the
    right face lay 0.93 m from the right arm's base, 0.05 m beyond
    ``reach.MAX_REACH``, and the turn was refused)."""
    sense = 1 if angle > 0.0 else -1
    for shift in COUPLE_SHIFTS:
        couple = couple_contacts(
            H_IO=H_IO,
            size=size,
            p_arms=p_arms,
            sense=sense,
            corner_margin=config.turn_corner_margin,
            shift=shift,
        )
        if couple is None:
            return None
        if within_reach is None or _reached(
            couple=couple, H_IO=H_IO, angle=angle, within_reach=within_reach
        ):
            return TurnPlan(
                points=couple.points,
                inward=couple.inward,
                sense=sense,
                angle=abs(angle),
            )
    return None


def _reached(*, couple, H_IO, angle, within_reach: WithinReach) -> bool:
    """Whether each arm reaches its contact at the start, half-way and at
    the end of the turn (the contacts ride round the box's centre)."""
    for arm, p in enumerate(couple.points):
        along = [rotated_point(p_obj=p, angle=a) for a in (0, angle / 2, angle)]
        if not within_reach(arm, object_to_image(H_IO=H_IO, p=np.array(along))):
            return False
    return True


def plan_turn(
    *,
    H_IO,
    target_corners,
    size,
    p_arms,
    y_obj,
    converges: bool,
    config: ParkConfig,
    within_reach: WithinReach | None = None,
) -> TurnPlan | None:
    """The turn first, if one is wanted (``pushing.box_rotation``). None
    when the push is predicted to park and the turn would be under
    ``turn_above_deg``, when it would be under ``turn_tol_deg``, or when
    no pair of faces looks at the two arms (or none within reach)."""
    angle, _ = turn_to_zero(
        H_IO=H_IO,
        target_corners=target_corners,
        size=size,
        y_obj=y_obj,
        component=_TURN_COMPONENT[config.turn_to],
    )
    degrees = abs(math.degrees(angle))
    wanted = not converges or (
        config.turn_above_deg > 0.0 and degrees > config.turn_above_deg
    )
    if not wanted or degrees < config.turn_tol_deg:
        return None
    return couple_turn(
        H_IO=H_IO,
        size=size,
        p_arms=p_arms,
        angle=angle,
        config=config,
        within_reach=within_reach,
    )
