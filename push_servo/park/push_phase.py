"""PUSH: the closed-loop push, one step per camera frame.

Each arm's desired marker point moves with its pusher's velocity from
``PusherAllocation`` (P1 eq. 5, 66-67), lifted from the left image to the
nominal top plane; its lead over the contact point (the pushing point,
which moves with the box) is at most ``max_lead`` along the push and
``max_side_lead`` across it, so the tool presses on the face and follows
it. Two feedbacks keep the box to the unicycle model that P1's law and the
planner's rollout assume (two pushers in sticking contact carry the box as
a rigid extension of themselves, so the arms' own errors move it off that
model):

- slip (``k_slip``): the box's sideways motion along ``x_obj``, measured
  between frames from the top-face homographies (``pushing.lateral_slip``)
  and summed over the push, is taken back by moving both pushers along
  the face;
- turn (``k_turn``): the commanded heading advances by the law's curvature
  ``omega / v`` times the box's measured forward progress; a lag of the
  box behind it advances each pusher by the lag times its lever arm
  (``pusher_leads``).

When the law stops the box (``v = 0``: forward-only, the goal beside
or behind it, which is how a push ends near its goal), the pushers let
go: their desired points stand ``preload`` behind the faces. The leads
built up while pushing carried it on (seeded seed 14 crept from 2.9 to
4.3 px in 6 s and ended 13.5 mm off; 8.4 mm with the leads cut to
``preload`` ahead of the faces), and so did the force the servo's
integrals had built against the box's friction: wide seed 1003's 3.4
kg box, its law at rest 4 mm from the goal, went on to 9.6 mm with the
pushers touching, 7.7 mm with them let go.

The push ends (``RETREAT``) when the image errors stay under
``rho_tol_px`` and ``phi_tol_deg`` for ``settle_time``, when it stalls
(``update_stall``), or when it is overdue (``push_overdue``: a box that
creeps, improving ``rho`` by a little now and then, resets the stall
monitor for ever; shipped seed 4022 crept from 15 to 8 px in the last
30 s of its 45), or when it brings the arms too near each other
(``Frame.arms_too_near``), which ends it as a stall (outcome
``ARMS_TOO_NEAR`` if no move follows).
"""

import math

import numpy as np

from push_servo.park.approach import plane_of, start_retreat
from push_servo.park.frame import Frame
from push_servo.park.motion import behind_contact, waypoint
from push_servo.park.phases import Phase, Setup, SupervisorState
from push_servo.park.top_plane import lift_velocity
from push_servo.pushing.control_law import reference_point
from push_servo.pushing.lateral_slip import lateral_displacement
from push_servo.pushing.polar_state import wrap_angle
from push_servo.scene.scenario import ParkConfig

_PROBE = 0.01
"""The object-frame offset (m) that gives the push's 3-D directions."""


def pusher_leads(*, leads, turn_leads, turn, r_x, max_lead):
    """The leads of the pushers' desired points over their contact points.

    The leads share a common part, so that the pushers press equally hard
    (one pusher pressing deeper than the other turns the box on its own),
    plus a turning part: a heading lag ``turn`` (rad) of the box behind the
    commanded heading is made up by advancing each pusher by ``turn`` times
    its lever arm ``r_x`` (P1 eq. 5: a pusher's speed along ``y`` is
    ``v + r_x omega``). No lead is above ``max_lead``, and there is no
    floor: a box that slides ahead is not chased.

    The common part is taken from the leads less the turning parts applied
    last time (``turn_leads``). Else the cap on the leading pusher, with no
    floor on the other, would drain the common part at every update, and
    both pushers would back away from a box that lags its heading.

    Args:
        leads: each pusher's lead (m) after this update's motion, before
            any correction.
        turn_leads: the turning part applied to each at the last update.
        turn: the heading lag times the turn gain (rad).
        r_x: each pushing point's lever arm about the motion axis (m).
        max_lead: the largest lead (m).

    Returns:
        ``(applied leads, turning parts applied)``, one entry per pusher.
    """
    base = np.asarray(leads, float) - np.asarray(turn_leads, float)
    base = np.full(base.shape, base.mean())
    capped = np.minimum(base, max_lead)
    applied = np.minimum(base + turn * np.asarray(r_x, float), max_lead)
    return applied, applied - capped


def law_time(*, rho0: float, rho_tol: float, k_rho: float, max_speed: float):
    """The time (s) P1's law takes to bring ``rho`` from ``rho0`` to
    ``rho_tol`` (px) on a straight run at the goal (eq. 24 with alpha = 0:
    ``rho' = -k_rho rho``), the speed capped at ``max_speed`` (px/s)."""
    if rho0 <= rho_tol:
        return 0.0
    knee = max(max_speed / k_rho, rho_tol)
    time = max(rho0 - knee, 0.0) / max_speed
    return time + math.log(min(rho0, knee) / rho_tol) / k_rho


def over_budget(
    state: SupervisorState, config: ParkConfig, *, planned: float
) -> bool:
    """Whether the move in contact (a turn or a push, begun at
    ``touch_t0``) has run longer than its budget: its ``planned`` duration
    (s) plus ``stall_time`` (the stall monitor's allowance, here for
    lagging the plan in total)."""
    return state.clock - state.touch_t0 > planned + config.stall_time


def push_overdue(state: SupervisorState, config: ParkConfig) -> bool:
    """Whether the push is ``over_budget``, planned at ``law_time`` from the
    ``rho`` it was planned at."""
    planned = law_time(
        rho0=state.move_rho,
        rho_tol=config.rho_tol_px,
        k_rho=config.k_rho,
        max_speed=config.max_push_speed_px,
    )
    return over_budget(state, config, planned=planned)


def update_stall(state: SupervisorState, *, x, setup: Setup) -> bool:
    """Counts the time without progress and returns whether the move has
    stalled: neither ``rho`` nor ``|phi|`` of ``x = [rho, alpha, phi]``
    has improved (by ``stall_rho_px`` or ``stall_phi_deg``) for
    ``stall_time``. The forward-only law has then run out of room
    (v ~ 0 with an error left). A frame without a finite state counts
    nothing.
    """
    config = setup.config
    if not np.all(np.isfinite(x)):
        return False
    rho, phi = float(x[0]), abs(float(x[2]))
    if rho < state.best_rho - config.stall_rho_px:
        state.best_rho = rho
        state.stall_time = 0.0
    if phi < state.best_phi - math.radians(config.stall_phi_deg):
        state.best_phi = phi
        state.stall_time = 0.0
    state.stall_time += setup.period
    if state.stall_time >= config.stall_time:
        state.stalled = True
    return state.stalled


def turn_error(frame: Frame, state: SupervisorState, config: ParkConfig):
    """Advances the commanded heading and returns how far the box lags it
    (rad, at most ``max_turn_lag_deg``).

    The heading advances by the commanded curvature ``omega / v`` times
    the distance the box's centre actually moved forward (along ``y``, in
    the image), not by ``omega dt``: a box that has not yet started to
    slide is not turned on its own (which would pivot it about a pusher),
    and a box that moves slower than commanded turns along the commanded
    path.
    """
    v, omega = frame.object_velocity
    G, y = frame.object_frame[0:2], frame.object_frame[2:4]
    step = G - state.G_last
    state.G_last = G.copy()
    forward = float(step @ y) if np.all(np.isfinite(step)) else 0.0
    turn = 0.0
    if v > 0.0 and forward > 0.0 and np.isfinite(omega):
        turn = omega / v * forward
    heading = frame.heading()
    ref = state.theta_ref + turn
    lag = math.radians(config.max_turn_lag_deg)
    error = float(np.clip(wrap_angle(angle=ref - heading), -lag, lag))
    state.theta_ref = heading + error
    return error


def summed_slip(frame: Frame, state: SupervisorState, config) -> float:
    """Adds the box's sideways motion since the last update to the push's
    summed slip and returns the sum (m, along ``x_obj``).

    Frames across a zoom are skipped: the image moves, the box may not.
    """
    H_now = frame.H_IO
    zoom = frame.zoom
    if abs(zoom / state.slip_zoom - 1.0) <= 1e-4:
        plan = state.push_plan()
        state.slip += lateral_displacement(
            H_prev=state.H_last,
            H_now=H_now,
            y_obj=plan.y_obj,
            p_ref=reference_point(
                pushing_obj=plan.p_obj, reference=config.reference
            ),
        )
    state.H_last = H_now.copy()
    state.slip_zoom = zoom
    return float(state.slip)


def push_step(
    frame: Frame, state: SupervisorState, setup: Setup
) -> tuple[SupervisorState, Phase]:
    """PUSH: one update of the closed-loop push (module docstring)."""
    state = state.copy()
    config, rig = setup.config, setup.models.rig
    height = setup.models.push_height
    plane = plane_of(state)
    x = frame.polar_state
    done = (
        np.all(np.isfinite(x))
        and x[0] < config.rho_tol_px
        and abs(math.degrees(x[2])) < config.phi_tol_deg
    )
    state.settle = state.settle + setup.period if done else 0.0
    update_stall(state, x=x, setup=setup)
    if state.settle < config.settle_time and push_overdue(state, config):
        # Ended as a stall: the retreat plans again if it made progress.
        state.stalled = state.overdue = True
    if frame.arms_too_near:
        # Ended as a stall too: the arms would meet if it went on.
        state.stalled = state.arms_near = True
    if state.settle >= config.settle_time or state.stalled:
        return start_retreat(frame, state, setup)
    plan = state.push_plan()
    x_obj = plan.x_obj
    slip_speed = -config.k_slip * summed_slip(frame, state, config)
    pushes = []
    for arm in state.arms:
        uv_dot = frame.tool_velocity[arm.pusher]
        speed = np.linalg.norm(uv_dot)
        if speed > config.max_push_speed_px:
            uv_dot = uv_dot * config.max_push_speed_px / speed
        # The desired point moves with the pusher's velocity (P1 eq. 66-67),
        # lifted to the top plane.
        q_contact = behind_contact(arm, behind=config.fingertip_radius)
        contact, uv = waypoint(
            frame=frame, rig=rig, plane=plane, q_obj=q_contact, height=height
        )
        ahead, _ = waypoint(
            frame=frame,
            rig=rig,
            plane=plane,
            q_obj=behind_contact(arm, behind=config.fingertip_radius - _PROBE),
            height=height,
        )
        y3 = (ahead - contact) / np.linalg.norm(ahead - contact)
        x3 = np.cross(plane.n, y3)
        v3 = lift_velocity(rig=rig, plane=plane, uv=uv, uv_dot=uv_dot, h=1e-2)
        if not np.all(np.isfinite(v3)):
            v3 = np.zeros(3)
        if slip_speed != 0.0:
            across, _ = waypoint(
                frame=frame,
                rig=rig,
                plane=plane,
                q_obj=q_contact + _PROBE * x_obj,
                height=height,
            )
            x3_obj = (across - contact) / np.linalg.norm(across - contact)
            v3 = v3 + slip_speed * x3_obj
        p_d = arm.pd + v3 * setup.period
        pushes.append((contact, y3, x3, v3, p_d - contact))
    turn = turn_error(frame, state, config) * config.k_turn
    leads, turn_leads = pusher_leads(
        leads=[push[4] @ push[1] for push in pushes],
        turn_leads=[arm.turn_lead for arm in state.arms],
        turn=turn,
        r_x=[plan.p_obj[arm.pusher] @ x_obj for arm in state.arms],
        max_lead=config.max_lead,
    )
    stopped = not frame.object_velocity[0] > 0.0
    if stopped:
        # The law stops the box (forward-only, its goal beside or behind
        # it): the pushers let go, so that neither the leads built up
        # while pushing nor the servo's force carries it on.
        leads = np.minimum(leads, -config.preload)
    for arm, push, lead, turn_lead in zip(
        state.arms, pushes, leads, turn_leads, strict=True
    ):
        contact, y3, x3, v3, offset = push
        arm.turn_lead = turn_lead
        side = np.clip(offset @ x3, -config.max_side_lead, config.max_side_lead)
        arm.pd = contact + lead * y3 + side * x3
        arm.vd = v3
    return state, Phase.PUSH
