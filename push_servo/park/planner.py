"""The supervisor's planner: which move to make from the current image.

``plan`` is a pure function of the image (the box's corners, the target
corners, the arms' markers) and the nominal box size:

0. A box at its goal's position (``AT_GOAL_M``, measured in the top
   face's metric coordinates) with its heading off is turned in place to
   the goal heading (``search_turn``'s first candidate), or refused: no
   push (``_final_turn``).
1. The push direction of least Lyapunov cost among the pushable directions
   (P1 sec. 4, eq. 55-59, ``choose_push_direction``) whose pushed face
   looks towards the arms, with the pushing points of sec. 5 (eq. 58-61),
   shared between the arms without one reaching across to the other's
   side (``park.arms_side``).
2. A rollout of P1's law from there (``choose_predicted_direction``): the
   cheapest such direction whose rollout parks the box.
3. A turn in place first (``park.couple_turn``, ``pushing.box_rotation``; ours,
   not P1's), when the rollout says one push cannot park the box or the
   push would have to turn it by more than ``turn_above_deg``.
4. When no direction is pushable from here, or none is predicted to park
   the box (and no turn of step 3 is planned), the smallest turn in place
   (``search_turn``: the goal heading for a box already at its goal, then
   15 deg steps up to 90 deg) after which the box is parked or a push
   from the turned box's image is predicted to park it; when none is, the
   turn after which a push is predicted to end nearest the goal. After
   the turn the planner runs again on the new image.
7. Or the turn in place to the goal heading (``heading_turn``): of the
   push from here, step 4's turn and this one, none predicted to park
   the box, the move predicted to end nearest the goal
   (``predicted_error``; on a tie the push, then step 4's turn), and
   with none of them a refusal.
8. A move not predicted to park the box is made only when it is
   predicted to end nearer the goal than the box stands, by
   ``progress.MIN_PROGRESS_M`` in ``predicted_error``
   (``progress.makes_progress``); else
   the planner refuses with ``NO_PROGRESS``: "until parked or no move
   makes progress" (issue 14).
5. Each pushing point goes to the arm whose marker is nearer (image).
   ``p_arms`` are the markers where the arms stood at home
   (``in_view.home_markers_in_view``): the arms' sides of the box.
6. With a reach test (``park.reach``), every contact asked of an arm is
   within its reach: a push's pushing points where the push starts (at
   the goal the face the arms push is within their reach in a fair
   setup, ``fair_setup.REACH``), a turn's contacts at its start, half-way
   and its end (the contacts ride round the box's centre). A direction or
   a turn that asks more is not taken.

It returns a ``Move`` or ``Refused(reason)``.
"""

import dataclasses as dc
import math

import numpy as np

from push_servo.park.arms_side import (
    WithinReach,
    arms_side_predicate,
    assign_pushers,
)
from push_servo.park.couple_turn import TurnPlan, couple_turn, plan_turn
from push_servo.park.goal_position import at_goal_position, goal_offset_m
from push_servo.park.progress import makes_progress, verdict_error
from push_servo.pushing.box_rotation import (
    heading_error,
    state_after_turn,
    turn_to_zero,
    turned_corners,
)
from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.plan import PushPlan
from push_servo.pushing.polar_state import (
    object_homography,
)
from push_servo.pushing.push_direction import choose_push_direction
from push_servo.pushing.push_prediction import (
    choose_predicted_direction,
)
from push_servo.scene.scenario import ParkConfig

TURN_SEARCH_DEG, TURN_SEARCH_STEP = 90, 15
"""The largest turn ``search_turn`` tries and its steps (deg, either
sense)."""


@dc.dataclass(frozen=True)
class Move:
    """The planner's choice: the push, and a turn first if one is wanted.

    ``prediction`` is the rollout's verdict ``[converges, position error
    (m), yaw error (deg), time (s)]`` (NaN when no rollout converged nor
    ran). ``pushers[i]``: the pushing point (0 left, 1 right) of arm ``i``.
    ``final_pose``: where that rollout ends, ``(x, y, yaw)`` in the frame
    of the box now (m, rad), for a push from here; None otherwise.
    """

    push: PushPlan
    prediction: np.ndarray
    pushers: tuple[int, int]
    turn: TurnPlan | None = None
    final_pose: np.ndarray | None = None


@dc.dataclass(frozen=True)
class Refused:
    """No feasible move, and why: ``NO_PUSH``, ``AT_GOAL_NO_TURN_NOW``,
    ``AT_GOAL_NO_TURN`` or ``NO_PROGRESS``, each a supervisor outcome of
    its own (``approach.REFUSAL_OUTCOMES``)."""

    reason: str


NO_PUSH = "no pushable face looks at the arms, and no turn the arms make helps"
AT_GOAL_NO_TURN_NOW = "at the goal's position; no turn allowed now"
AT_GOAL_NO_TURN = "at the goal's position; no turn the arms can make parks it"
NO_PROGRESS = "no move is predicted to bring the box nearer its goal"


def _push_move(
    *, corners, H_IO, target_corners, p_arms, config, rules, within_reach
):
    """The push of steps 1-2 from ``corners``: (choice, predicted) or
    None when no direction is pushable."""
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
        turn_efficiency=config.turn_efficiency,
        **rules,
    )
    return choice, predicted


def _ranked_error(move: Move) -> float:
    """``verdict_error`` of a move's verdict; inf for a push with no
    rollout."""
    error = verdict_error(move.prediction)
    return error if math.isfinite(error) else math.inf


def _verdict(pred) -> np.ndarray:
    return np.array(
        [
            float(pred.converges),
            pred.position_error,
            pred.yaw_error_deg,
            pred.time,
        ]
    )


def _goal_heading_turn(*, H_IO, target, size) -> float:
    """The turn in place (rad, signed, object frame) that gives the box
    the goal's heading (``turn_to_zero`` of ``phi_bar``)."""
    angle, _ = turn_to_zero(
        H_IO=H_IO,
        target_corners=target,
        size=size,
        y_obj=np.array([0.0, 1.0]),
        component=2,
    )
    return angle


def _candidate_turns(*, H_IO, target, size, at_goal, config):
    """The turns ``search_turn`` tries (signed, rad), in order: the one
    that gives the goal heading (``turn_to_zero``) when the box is at the
    goal's position already (``at_goal``), then the grid, smallest
    first."""
    angles = []
    if at_goal:
        angle = _goal_heading_turn(H_IO=H_IO, target=target, size=size)
        if abs(angle) <= math.radians(TURN_SEARCH_DEG):
            angles.append(angle)
    for deg in range(TURN_SEARCH_STEP, TURN_SEARCH_DEG + 1, TURN_SEARCH_STEP):
        angles += [math.radians(deg), -math.radians(deg)]
    return angles


def search_turn(
    *,
    H_IO,
    target_corners,
    p_arms,
    size,
    config: ParkConfig,
    rules,
    within_reach: WithinReach | None = None,
) -> tuple[TurnPlan, PushPlan, np.ndarray] | None:
    """The first turn in place of ``_candidate_turns`` (the goal heading
    for a box at its goal's position, then ``TURN_SEARCH_STEP`` steps,
    either sense, up to ``TURN_SEARCH_DEG``) after which the box is
    parked, or the push of steps 1-2, planned on the turned box's image
    (``turned_corners``), is predicted to park it: the turn, that push and
    its verdict. When no turn does, the turn after which a push is at
    least possible and is predicted to end nearest the goal
    (``predicted_error``) among those the arms can make (``couple_turn``):
    a move that makes progress, after which the planner runs again on the
    new image. None when no turn the arms can make leaves a face to
    push."""
    target = np.asarray(target_corners, float).reshape(4, 2)

    def state(angle):  # rho, alpha, phi of the box turned by ``angle``
        return state_after_turn(
            H_IO=H_IO,
            target_corners=target,
            size=size,
            y_obj=[0, 1],
            angle=angle,
        )

    x0 = state(0.0)
    at_goal = x0[0] < config.rho_tol_px or at_goal_position(
        H_IO=H_IO, target_corners=target
    )

    def turn_by(angle):  # the couple's turn by ``angle``
        return couple_turn(
            H_IO=H_IO,
            size=size,
            p_arms=p_arms,
            angle=angle,
            config=config,
            within_reach=within_reach,
        )

    fallback, fallback_error = None, math.inf
    for angle in _candidate_turns(
        H_IO=H_IO, target=target, size=size, at_goal=at_goal, config=config
    ):
        corners = turned_corners(H_IO=H_IO, size=size, angle=angle)
        found = _push_move(
            corners=corners,
            H_IO=object_homography(corners=corners, size=size),
            target_corners=target,
            p_arms=p_arms,
            config=config,
            rules=rules,
            within_reach=within_reach,
        )
        x = state(angle)
        # A turn in place leaves the centre where it is.
        parked = (x[0] < config.rho_tol_px or at_goal) and abs(
            math.degrees(x[2])
        ) < config.phi_tol_deg
        predicted = None if found is None else found[1]
        converges = predicted is not None and predicted.prediction.converges
        if not (parked or converges):
            if predicted is not None:
                error = verdict_error(_verdict(predicted.prediction))
                turn = turn_by(angle) if error < fallback_error else None
                if turn is not None:  # The arms make this turn.
                    fallback, fallback_error = (turn, predicted), error
            continue
        turn = turn_by(angle)
        if turn is None:
            continue
        if converges:
            push = PushPlan(y_obj=predicted.y_obj, p_obj=predicted.pushing_obj)
            return turn, push, _verdict(predicted.prediction)
        # Parked by the turn alone: the push after it is never made (WAIT
        # ends the episode), so any plan will do: the couple's.
        push = PushPlan(y_obj=-turn.inward[0], p_obj=turn.points)
        return turn, push, np.array([1.0, 0.0, 0.0, 0.0])
    if fallback is not None:
        turn, predicted = fallback
        push = PushPlan(y_obj=predicted.y_obj, p_obj=predicted.pushing_obj)
        return turn, push, _verdict(predicted.prediction)
    return None


def plan(
    *,
    corners,
    H_IO,
    target_corners,
    p_arms,
    size,
    gains: PolarGains,
    config: ParkConfig,
    may_turn: bool,
    within_reach: WithinReach | None = None,
) -> Move | Refused:
    """The next move from the current image (see the module docstring).

    Args:
        corners: the box's top corners in the left image ``(4, 2)``.
        H_IO: their homography (metric object -> image).
        target_corners: the goal's corners in the current image.
        p_arms: the arms' markers in the left image ``(2, 2)``.
        size: the box's nominal top-face size (m).
        gains: P1's law.
        config: the park configuration.
        may_turn: whether a turn first may be planned (not right after
            one, unless no push is feasible: ``approach.wait_step``).
        within_reach: the arms' reach test (step 6); None: no test.
    """
    rules = dict(
        gains=gains,
        size=size,
        mu=config.mu,
        delta_gamma=math.radians(config.delta_gamma_deg),
        max_lever=None,
    )

    def searched():  # The turn search of step 4 from this image.
        return search_turn(
            H_IO=H_IO,
            target_corners=target_corners,
            p_arms=p_arms,
            size=size,
            config=config,
            rules=rules,
            within_reach=within_reach,
        )

    heading = heading_error(
        corners=corners, target_corners=target_corners, size=size
    )
    if abs(math.degrees(heading)) >= config.phi_tol_deg and at_goal_position(
        H_IO=H_IO, target_corners=target_corners
    ):
        return _final_turn(
            search=searched,
            H_IO=H_IO,
            p_arms=p_arms,
            may_turn=may_turn and config.turn_first,
        )
    found = _push_move(
        corners=corners,
        H_IO=H_IO,
        target_corners=target_corners,
        p_arms=p_arms,
        config=config,
        rules=rules,
        within_reach=within_reach,
    )
    move = None
    if found is not None:
        choice, predicted = found
        y_obj = choice.y_obj
        p_obj = np.stack([choice.pushing.p_left, choice.pushing.p_right])
        prediction = np.full(4, math.nan)
        turn = final_pose = None
        if predicted is not None:
            y_obj, p_obj = predicted.y_obj, predicted.pushing_obj
            prediction = _verdict(predicted.prediction)
            final_pose = predicted.prediction.final_pose
            if config.turn_first and may_turn:
                turn = plan_turn(
                    H_IO=H_IO,
                    target_corners=target_corners,
                    size=size,
                    p_arms=p_arms,
                    y_obj=y_obj,
                    converges=predicted.prediction.converges,
                    config=config,
                    within_reach=within_reach,
                )
        move = Move(
            push=PushPlan(y_obj=y_obj, p_obj=p_obj),
            prediction=prediction,
            pushers=assign_pushers(H_IO=H_IO, p_obj=p_obj, p_arms=p_arms),
            turn=turn,
            final_pose=final_pose,
        )
        if turn is not None or prediction[0] > 0.5:
            return move
    if may_turn and config.turn_first:
        found = searched()
        options = [] if move is None else [move]
        if found is not None:
            searched_move = _turn_move(searched=found, H_IO=H_IO, p_arms=p_arms)
            if found[2][0] > 0.5:
                return searched_move
            options.append(searched_move)
        turn = heading_turn(
            H_IO=H_IO,
            target_corners=target_corners,
            p_arms=p_arms,
            size=size,
            config=config,
            within_reach=within_reach,
        )
        if turn is not None:
            options.append(turn)
        if options:
            # The nearest end; on a tie the push, then the searched turn.
            move = min(options, key=_ranked_error)
    if move is None:
        return Refused(reason=NO_PUSH)
    if not makes_progress(
        prediction=move.prediction,
        offset_m=goal_offset_m(H_IO=H_IO, target_corners=target_corners),
        heading=heading,
    ):
        return Refused(reason=NO_PROGRESS)
    return move


def heading_turn(
    *,
    H_IO,
    target_corners,
    p_arms,
    size,
    config: ParkConfig,
    within_reach: WithinReach | None = None,
) -> Move | None:
    """Step 7, the last resort: with no turn after which a push helps,
    the turn in place to the goal heading, when the heading is off by
    ``phi_tol_deg`` or more and the arms make that turn
    (``couple_turn``); else None. ``plan`` takes it when neither the push
    from here nor ``search_turn``'s best turn is predicted to end nearer
    the goal (``predicted_error``). A turn leaves the centre where it is,
    so the box ends nearer its goal pose than it stands. Wide seed 1012
    stood 6.6 mm from its goal's position (just beyond ``AT_GOAL_M``) with
    its heading 10.6 deg off and was refused; 1002 stood 6.1 mm off with
    the heading 2.6 deg off, and the push planned from there was
    predicted to end where it stood (it did, and stalled).
    The verdict is the turn's own: not converged, the position error left
    (``goal_offset_m``), no yaw error."""
    target = np.asarray(target_corners, float).reshape(4, 2)
    angle = _goal_heading_turn(H_IO=H_IO, target=target, size=size)
    degrees = abs(math.degrees(angle))
    if not config.phi_tol_deg <= degrees <= TURN_SEARCH_DEG:
        return None
    turn = couple_turn(
        H_IO=H_IO,
        size=size,
        p_arms=p_arms,
        angle=angle,
        config=config,
        within_reach=within_reach,
    )
    if turn is None:
        return None
    offset = goal_offset_m(H_IO=H_IO, target_corners=target)
    push = PushPlan(y_obj=-turn.inward[0], p_obj=turn.points)
    return _turn_move(
        searched=(turn, push, np.array([0.0, offset, 0.0, 0.0])),
        H_IO=H_IO,
        p_arms=p_arms,
    )


def _final_turn(*, search, H_IO, p_arms, may_turn: bool) -> Move | Refused:
    """Step 0 of ``plan``: a box at its goal's position (``AT_GOAL_M``)
    is turned in place to the goal heading (``search``: the plan's
    ``search_turn``, whose first candidate that is), or refused. A push
    from there cannot take out the few millimetres that are left without
    moving the heading (forward only: with ideal pushers a box 12 mm off
    its goal with the heading right parks from 3 of 8 bearings, shipped
    seeds 6165 and 6196 stalled there), and a heading of a few degrees is
    under what a turn before a push is planned for (``turn_tol_deg``)."""
    if not may_turn:
        return Refused(reason=AT_GOAL_NO_TURN_NOW)
    found = search()
    if found is None or found[2][0] < 0.5:
        return Refused(reason=AT_GOAL_NO_TURN)
    return _turn_move(searched=found, H_IO=H_IO, p_arms=p_arms)


def _turn_move(*, searched, H_IO, p_arms) -> Move:
    """The ``Move`` of ``search_turn``'s answer ``(turn, push, verdict)``,
    each pushing point to the arm whose marker is nearer."""
    turn, push, prediction = searched
    return Move(
        push=push,
        prediction=prediction,
        pushers=assign_pushers(H_IO=H_IO, p_obj=push.p_obj, p_arms=p_arms),
        turn=turn,
    )
