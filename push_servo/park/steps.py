"""One supervisor update: the bookkeeping and the current phase's step.

``advance`` is what ``PushSupervisor`` calls once per camera frame. It
keeps the phase clock (which runs only while every feature is seen: when
one is lost the arms hold still and the phase waits, P2 sec. V), follows a
zoom of the cameras, gives up in WAIT when the features are never seen
and in any phase when they stay lost for ``features_lost_timeout``, and
calls the step of the current phase from ``STEPS``. Every hand-over
is checked against ``phases.TRANSITIONS``.
"""

import dataclasses as dc

from push_servo.park.approach import (
    move_step,
    plane_of,
    retreat_step,
    wait_step,
)
from push_servo.park.phases import (
    TERMINAL,
    TRANSITIONS,
    Frame,
    Outcome,
    Phase,
    Setup,
    SupervisorState,
)
from push_servo.park.push_phase import push_step
from push_servo.park.top_plane import plane_after_zoom, zoom_depth_scale
from push_servo.park.turn_phase import turn_step


def _stay(frame: Frame, state: SupervisorState, setup: Setup):
    return state, state.phase


STEPS = {
    Phase.WAIT: wait_step,
    Phase.LIFT: move_step,
    Phase.ABOVE: move_step,
    Phase.DOWN: move_step,
    Phase.CONTACT: move_step,
    Phase.TURN: turn_step,
    Phase.PUSH: push_step,
    Phase.RETREAT: retreat_step,
    Phase.DONE: _stay,
    Phase.FAILED: _stay,
}
"""The step function of each phase, ``step(frame, state, setup)``."""


def follow_zoom(state: SupervisorState, *, zoom: float) -> None:
    """Re-expresses the stored 3-D points after a zoom of both cameras.

    The waypoints, the desired points and the top plane are mapped as the
    nominal reconstruction of the same table changes with the zoom
    (``top_plane.zoom_depth_scale``), so that they stay where they were on
    the table; ``k`` is the change of the target transfer's scale since
    the plane was fitted.
    """
    if state.plane_scale <= 0.0:
        return  # No plan (nor plane) yet.
    k = zoom / state.plane_scale
    if abs(k - 1.0) <= 1e-4:
        return
    S = zoom_depth_scale(k=k)
    for arm in state.arms:
        arm.p0, arm.p1 = arm.p0 * S, arm.p1 * S
        arm.pd, arm.vd = arm.pd * S, arm.vd * S
    plane = plane_after_zoom(plane=plane_of(state), k=k)
    state.plane_n, state.plane_d = plane.n, plane.d
    state.plane_scale = zoom


def advance(
    frame: Frame, state: SupervisorState, setup: Setup
) -> SupervisorState:
    """The supervisor's state after the update at ``frame.t``."""
    state = state.copy()
    config = setup.config
    ok = frame.features_ok
    dt = frame.t - state.t_last
    if state.enabled:
        state.clock += dt
    state.t_last = frame.t
    state.enabled = ok
    phase = state.phase
    if phase != Phase.WAIT:
        follow_zoom(state, zoom=frame.zoom)
    first = state.pushes == 0 and not state.turned
    never_seen = phase == Phase.WAIT and first
    state.lost_time = 0.0 if ok else state.lost_time + dt
    if never_seen and not ok and frame.t > config.wait_timeout:
        phase = Phase.FAILED
        state.outcome = Outcome.NOT_SEEN
    elif (
        not never_seen
        and phase not in TERMINAL
        and state.lost_time > config.features_lost_timeout
    ):
        phase = Phase.FAILED  # The arms already hold still.
        state.outcome = Outcome.FEATURES_LOST
    elif ok and phase not in TERMINAL:
        state, phase = STEPS[phase](frame, state, setup)
        if phase != state.phase and phase not in TRANSITIONS[state.phase]:
            raise RuntimeError(
                f"the {state.phase.name} step handed over to {phase.name}, "
                "which phases.TRANSITIONS does not allow"
            )
    return dc.replace(state, phase=phase)
