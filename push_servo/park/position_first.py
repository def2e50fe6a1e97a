"""Position first: the goal's position with the heading the box has, then
the final turn at the goal.

Forward only, P1's law takes out a heading error by travel (``|omega| <=
v / r``, eq. 43-44), and near its goal the box has none left: a box a
few centimetres beside its goal with the heading right, or at a few
centimetres with the heading off, stalls (wide seeds 1005, 1006, 1011
and 1019 ended 15-33 mm off so, after a first push that did not follow
its rollout). No push towards the goal pose is then predicted to park
it, but a push towards its position is: the law pushes towards a target
turned in place, about the goal's centre, to the heading the box has
(``reheaded_target``), so that only the position is left to it; the
planner's step 0 then turns the box in place at the goal.

``position_first`` is the planner's step 8 (``park.planner``): the
smallest turn in place (none first, then ``TURN_SEARCH_STEP`` steps)
after which such a push is predicted to reach the turned target, and
after which the final turn at the goal is one the arms make
(``couple_turn`` at the turned target's pose, within reach). A turn
found first is made as a turn (the planner runs again on the new image
after it, and finds the push). Not P1's: it composes P1's law with our
turns in place.
"""

import dataclasses as dc
import math

import numpy as np

from push_servo.park.couple_turn import TurnPlan, couple_turn
from push_servo.park.push_move import (
    TURN_SEARCH_DEG,
    TURN_SEARCH_STEP,
    goal_heading_turn,
    push_move,
)
from push_servo.pushing.box_rotation import turn_since, turned_corners
from push_servo.pushing.polar_state import object_homography


@dc.dataclass(frozen=True)
class PositionFirst:
    """A push towards the goal's position: the turn first (None: push
    from here), the push's ``(choice, predicted)`` (``push_move``, from
    the turned box) and ``target_turn``, how far (rad, signed, object
    frame) the target is turned for that push (``reheaded_target``)."""

    turn: TurnPlan | None
    found: tuple
    target_turn: float


def reheaded_target(*, corners, target_corners, size):
    """The target turned in place about the goal's centre to the heading
    of the box at ``corners``: ``(corners (4, 2), angle (rad))``. The angle
    is the box's turn from the target's heading, measured in the target's
    top face (metric, ``turn_since``)."""
    target = np.asarray(target_corners, float).reshape(4, 2)
    H_T = object_homography(corners=target, size=size)
    angle = turn_since(H_then=H_T, corners=corners, size=size)
    return turned_corners(H_IO=H_T, size=size, angle=angle), angle


def _final_turn_made(*, target, reheaded, size, p_arms, config, within_reach):
    """Whether the arms make the turn at the goal from ``reheaded`` (the
    box at the goal's position) to the goal's heading."""
    H_goal = object_homography(corners=reheaded, size=size)
    angle = goal_heading_turn(H_IO=H_goal, target=target, size=size)
    if abs(angle) > math.radians(TURN_SEARCH_DEG):
        return False
    turn = couple_turn(
        H_IO=H_goal,
        size=size,
        p_arms=p_arms,
        angle=angle,
        config=config,
        within_reach=within_reach,
    )
    return turn is not None


def position_first(
    *,
    H_IO,
    target_corners,
    p_arms,
    size,
    config,
    rules,
    may_turn: bool,
    within_reach=None,
) -> PositionFirst | None:
    """The planner's step 8 (module docstring), or None. ``may_turn``
    false: the push from here only."""
    target = np.asarray(target_corners, float).reshape(4, 2)
    angles = [0.0]
    steps = range(TURN_SEARCH_STEP, TURN_SEARCH_DEG + 1, TURN_SEARCH_STEP)
    for deg in steps if may_turn else ():
        angles += [math.radians(deg), -math.radians(deg)]
    for angle in angles:
        corners = turned_corners(H_IO=H_IO, size=size, angle=angle)
        H = object_homography(corners=corners, size=size)
        reheaded, target_turn = reheaded_target(
            corners=corners, target_corners=target, size=size
        )
        if abs(target_turn) < math.radians(config.phi_tol_deg):
            continue  # The goal itself: steps 1-4 tried it.
        found = push_move(
            corners=corners,
            H_IO=H,
            target_corners=reheaded,
            p_arms=p_arms,
            config=config,
            rules=rules,
            within_reach=within_reach,
        )
        if found is None or found[1] is None:
            continue
        if not found[1].prediction.converges:
            continue
        if not _final_turn_made(
            target=target,
            reheaded=reheaded,
            size=size,
            p_arms=p_arms,
            config=config,
            within_reach=within_reach,
        ):
            continue
        turn = None
        if angle != 0.0:
            turn = couple_turn(
                H_IO=H_IO,
                size=size,
                p_arms=p_arms,
                angle=angle,
                config=config,
                within_reach=within_reach,
            )
            if turn is None:
                continue
        return PositionFirst(turn=turn, found=found, target_turn=target_turn)
    return None
