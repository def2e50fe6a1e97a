"""Whether a move helps: predicted before it, measured after it.

- ``makes_progress``: the planner's step 8, a move not predicted to park
  the box is made only when its rollout ends nearer the goal than the
  box stands (``planner.NO_PROGRESS`` otherwise).
- ``made_progress`` and ``worth_another_move``: after a stalled push, in
  RETREAT, whether it brought the box nearer in the image and whether
  what is left is an error another move can take (then WAIT plans
  again).
- ``near_enough``: the box within the task's tolerance in the image,
  where no move is left the episode ends DONE (``Outcome.NEAREST``).
"""

import math

import numpy as np

from push_servo.park.frame import Frame
from push_servo.park.goal_position import at_goal_position, within_tolerance
from push_servo.park.phases import Setup, SupervisorState, target_in_view
from push_servo.pushing.box_rotation import heading_error
from push_servo.pushing.push_prediction import predicted_error

MIN_PROGRESS_M = 0.001
"""The least a move not predicted to park the box must be predicted to
take off ``predicted_error`` (m) to be made. Shipped seeds 6772 and 6800
stood 8 mm beside their goals with the heading right after their first
push (within the task's 1 cm): the push planned from there was predicted
to end as far off, and it pushed them 11-12 mm off instead."""
REPLAN_RHO_PX = 5.0
REPLAN_PHI_DEG = 2.0
"""The progress (image) a stalled push must have made to be followed by
another plan rather than end the episode."""


def makes_progress(*, prediction, offset_m: float, heading: float) -> bool:
    """The planner's step 8: whether a move whose verdict is
    ``prediction`` ``[converges, m, deg, s]`` (``planner.Move``) is
    predicted to park the box or to end nearer the goal than the box
    stands, ``offset_m`` from the goal's position (``goal_offset_m``)
    with its heading off by ``heading`` (rad), by ``MIN_PROGRESS_M`` in
    ``predicted_error``. A push with no rollout (NaN verdict) is not
    judged: True."""
    if prediction[0] > 0.5 or not math.isfinite(prediction[1]):
        return True
    now = predicted_error(
        position_error=offset_m, yaw_error_deg=math.degrees(heading)
    )
    return verdict_error(prediction) < now - MIN_PROGRESS_M


def verdict_error(verdict) -> float:
    """``predicted_error`` of a verdict ``[converges, m, deg, s]``."""
    return predicted_error(position_error=verdict[1], yaw_error_deg=verdict[2])


def worth_another_move(frame: Frame, setup: Setup) -> bool:
    """Whether the error left after a stalled push is one another move can
    take: ``rho`` above ``terminal_rho_px`` (below it P1's law is already
    in its last, turning part, and a new approach would end no nearer),
    ``|phi|`` above twice ``turn_tol_deg`` (a turn in place can take it),
    at the goal's position (``at_goal``), ``|phi|`` above
    ``phi_tol_deg`` (the planner's final turn takes it), or the box not
    at its goal's position: ``rho`` in pixels says nothing of metres, and
    under ``terminal_rho_px`` shipped seed 6453 (a 455 px lens) stood
    15.7 mm beside its goal, 5.2 px. A frame that does not show the box
    leaves it to WAIT, which takes the arms out of its view
    (``park.view``) and plans from the first frame that shows it (or
    names the loss): True. Shipped seed 6758 ended "stalled" 111 mm off
    so, the box hidden at the retreat's end.
    """
    config = setup.config
    x = frame.polar_state
    if not np.all(np.isfinite(x)):
        return True
    phi_deg = abs(np.degrees(float(x[2])))
    return (
        float(x[0]) > config.terminal_rho_px
        or phi_deg > 2.0 * config.turn_tol_deg
        # At the goal's position |phi| over phi_tol_deg (the final turn),
        # anywhere else whatever |phi| is.
        or phi_deg > config.phi_tol_deg
        or not at_goal(frame, setup)
    )


def at_goal(frame: Frame, setup: Setup) -> bool:
    """Whether the box stands at its goal's position in this frame
    (``goal_position.at_goal_position``: what is left is its heading)."""
    return at_goal_position(
        H_IO=frame.H_IO,
        target_corners=target_in_view(
            models=setup.models, transfer=frame.transfer
        ),
    )


def near_enough(frame: Frame, setup: Setup) -> bool:
    """Whether the image puts the box within the task's tolerance of its
    goal (``goal_position.within_tolerance``): where no move is left (a
    refusal, a stall or an overrun with nothing another move can take)
    the episode then ends DONE, ``NEAREST``, not FAILED. On fresh shipped
    seeds 6801-6850 three episodes ended FAILED (two stalls, a refusal)
    with the box 4-8 mm from its goal."""
    if not np.all(np.isfinite(frame.H_IO)):
        return False
    target = target_in_view(models=setup.models, transfer=frame.transfer)
    return within_tolerance(
        H_IO=frame.H_IO,
        target_corners=target,
        heading=heading_error(
            corners=frame.corners_left,
            target_corners=target,
            size=setup.models.box_size,
        ),
    )


def made_progress(state: SupervisorState) -> bool:
    """Whether the push since the last plan brought the box nearer its
    goal in the image: the best ``rho`` of the push (its stall monitor's)
    down by ``REPLAN_RHO_PX`` from the plan's, or the best ``|phi|`` by
    ``REPLAN_PHI_DEG``."""
    return state.best_rho < state.move_rho - REPLAN_RHO_PX or (
        state.best_phi < state.move_phi - np.radians(REPLAN_PHI_DEG)
    )
