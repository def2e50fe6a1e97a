"""TURN: the box turned in place with a couple, one step per camera frame.

Both pushers carry their contact points round the box's centre as it was
at contact (the top face's homography then, ``turn_H0``), so that the two
opposite pushes also hold the box in place. The commanded angle grows at
``turn_rate_deg_s`` up to the planned turn, and never more than
``turn_lead_deg`` ahead of the box's measured turn; the pushers follow
that angle, not the box, so a box that runs ahead is not chased. They
press ``turn_press`` into the faces. The box's turn is measured between
the top face's homographies (``box_rotation.turn_since``, metric), from
the one when the turn was planned (what the approach and the contact
turned counts). Done when it stays within
``turn_tolerance`` of the planned angle (``turn_tol_deg`` for a turn
before a push, less for the planner's few-degree final turn at the goal)
or beyond for ``settle_time``, when it stops growing for
``stall_time``, when it is overdue (``turn_overdue``: a box that turns
only by creeps resets the stall monitor again and again; wide seed 1003
spent 40 s in TURN so), or when it brings the arms too near each other
(``Frame.arms_too_near``). Then the arms retreat and the push is planned
from the image, whatever the turn has reached. A zoom during the turn is
followed by carrying the contact-time homography through the change of
the target transfer (``homography_after_zoom``). P1 has no such move: it
is ours (``pushing.box_rotation``).
"""

import math

import numpy as np

from push_servo.park.approach import plane_of, start_retreat
from push_servo.park.frame import Frame
from push_servo.park.motion import behind_contact
from push_servo.park.phases import (
    Phase,
    Setup,
    SupervisorState,
)
from push_servo.park.push_phase import over_budget, update_stall
from push_servo.park.top_plane import point_above
from push_servo.pushing.box_rotation import (
    homography_after_zoom,
    rotated_point,
    turn_since,
)
from push_servo.pushing.pushing_points import object_to_image

_CONSTANT_RHO = 1e6


def turn_tolerance(*, angle: float, config) -> float:
    """How near the ``angle`` (rad) it has to make a turn is done (rad): a
    quarter of the angle, no less than ``phi_tol_deg`` and no more than
    ``turn_tol_deg``. A turn before a push stops within ``turn_tol_deg``;
    the planner's final turn at the goal, a few degrees, within what the
    goal asks (with ``turn_tol_deg`` a 2.6 deg turn was done before it
    began)."""
    degrees = 0.25 * abs(math.degrees(angle))
    return math.radians(
        min(config.turn_tol_deg, max(config.phi_tol_deg, degrees))
    )


def turn_overdue(state: SupervisorState, config) -> bool:
    """Whether the turn is ``over_budget``, planned as its angle at
    ``turn_rate_deg_s``."""
    planned = math.degrees(state.turn_target) / config.turn_rate_deg_s
    return over_budget(state, config, planned=planned)


def turn_step(
    frame: Frame, state: SupervisorState, setup: Setup
) -> tuple[SupervisorState, Phase]:
    """TURN: one update of the turn in place (module docstring)."""
    state = state.copy()
    config, models = setup.config, setup.models
    sense = state.turn_sense

    def since(H, T):  # The box's turn in the planned sense since H.
        if frame.transfer is not None:
            # The cameras may have zoomed since.
            H = homography_after_zoom(H_IO=H, T_then=T, T_now=frame.transfer)
        return sense * turn_since(
            H_then=H, corners=frame.corners_left, size=models.box_size
        )

    if not np.all(np.isfinite(state.turn_H_start)):
        state.turn_H_start = frame.H_IO.copy()
        # What the approach and the contact turned already counts.
        before = since(state.turn_H_plan, state.turn_T_plan)
        if np.isfinite(before):
            planned = state.turn_target
            state.turn_target = planned - before
            if state.turn_target <= turn_tolerance(
                angle=planned, config=config
            ):
                # Turned enough on the way in: pressing on would turn it
                # past (shipped seed 6171's couple turned its box 2.9 deg
                # as it touched it, then 2.4 deg more as it pressed).
                state.reset_stall()
                return start_retreat(frame, state, setup)
    goal = state.turn_target
    turned = since(state.turn_H_start, state.turn_T0)
    tol = turn_tolerance(angle=goal, config=config)
    state.settle = state.settle + setup.period if turned > goal - tol else 0.0
    # The stall monitor sees the angle left to turn as its phi (and a
    # constant rho, which shows no progress).
    stalled = update_stall(
        state, x=np.array([_CONSTANT_RHO, 0.0, goal - turned]), setup=setup
    )
    if (
        state.settle >= config.settle_time
        or stalled
        or turn_overdue(state, config)
        or frame.arms_too_near
    ):
        state.reset_stall()
        return start_retreat(frame, state, setup)
    last = state.turn_angle
    angle = max(
        last,
        min(
            goal,
            last + math.radians(config.turn_rate_deg_s) * setup.period,
            turned + math.radians(config.turn_lead_deg),
        ),
    )
    state.turn_angle = angle
    H0 = state.turn_H0
    if frame.transfer is not None:
        # The cameras may have zoomed since contact.
        H0 = homography_after_zoom(
            H_IO=H0, T_then=state.turn_T0, T_now=frame.transfer
        )
    press = config.fingertip_radius - config.turn_press
    plane = plane_of(state)
    for arm in state.arms:
        q = rotated_point(
            p_obj=behind_contact(arm, behind=press), angle=sense * angle
        )
        uv = object_to_image(H_IO=H0, p=q)
        new = point_above(
            rig=models.rig, plane=plane, uv=uv, height=models.push_height
        )
        current = arm.pd + arm.vd * setup.period
        arm.pd = current
        arm.vd = (new - current) / setup.period
    return state, Phase.TURN
