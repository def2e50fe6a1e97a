"""On the way between contacts, the arm that closes in on the other waits.

In the phases whose markers follow straight segments (``WAY``: LIFT,
ABOVE, DOWN, RETREAT) both arms move at once, and their links can meet
while their fingertips stay apart: wide seed 1009's retreat took the
arms' clearance (``control.arm_clearance``) from 7 cm to 0 in 0.5 s, and
they met at 3 kN, link 5 on link 6; 1010 met at 2 kN in ABOVE. The
supervisor sees the clearance and each arm's share of the speed at which
it shrinks (``Frame.closing``: from the arms' joint velocities and their
nominal kinematics, no camera). ``give_way`` looks ``LOOKAHEAD`` ahead:
when the clearance would fall under ``arm_clearance.STOP`` by then, the
arm that closes in faster stops where it is, and its segment goes on from
there once the other's has ended (``motion.stagger``'s rule, taken when
the arms themselves show it is needed). An arm gives way once per phase.
If the arms still close in (the waiting arm sets off again, or the other
one closes in too), both hold where they are and the episode ends
``Outcome.ARMS_BLOCKED``, before they touch.
"""

from push_servo.control.arm_clearance import STOP
from push_servo.park.approach import hold_here
from push_servo.park.frame import Frame
from push_servo.park.motion import desired_point, start_segment
from push_servo.park.phases import Outcome, Phase, Setup, SupervisorState

WAY = (Phase.LIFT, Phase.ABOVE, Phase.DOWN, Phase.RETREAT)
"""The phases in which an arm may give way to the other."""
LOOKAHEAD = 3
"""How many supervisor updates ahead (one per camera frame, 40 ms) the
clearance is extrapolated at its closing speed: the time an arm takes to
stop once its desired point stands still. At wide seed 1009's 0.2 m/s of
closing, the guard acts 2.4 cm before ``STOP``."""


CLOSING_NOISE = 0.05
"""Closing speeds under this (m/s) are not counted as an arm closing in:
the shares of arms that only follow their segments' ends jitter by up to
0.05 m/s either way (wide seed 1009, in DOWN and RETREAT)."""


def moving(state: SupervisorState, arm: int) -> bool:
    """Whether the arm's segment is under way (started, not ended)."""
    a = state.arms[arm]
    return a.t0 <= state.clock < a.t0 + a.T


def wait_for_other(state: SupervisorState, *, arm: int, setup: Setup) -> None:
    """Stops ``arm`` where its desired point is now and starts the rest of
    its segment when the other arm's ends, at the approach speed."""
    a, other = state.arms[arm], state.arms[1 - arm]
    here, _ = desired_point(state=state, arm=a, t=state.t_last)
    start_segment(
        a,
        start=here,
        end=a.p1,
        clock=max(state.clock, other.t0 + other.T),
        speed=setup.config.approach_speed,
        min_time=setup.config.min_segment_time,
    )


def give_way(
    frame: Frame, state: SupervisorState, setup: Setup
) -> Phase | None:
    """The guard of the module note for one update (``state`` is changed
    in place): FAILED when the arms are blocked, else None."""
    if state.phase not in WAY or len(state.arms) != 2:
        return None
    closing = frame.closing
    horizon = LOOKAHEAD * setup.period
    if frame.clearance - horizon * (closing[0] + closing[1]) >= STOP:
        return None
    arm = 0 if closing[0] >= closing[1] else 1
    if closing[arm] <= CLOSING_NOISE:
        return None  # Near, but not closing in.
    if moving(state, arm) and state.giving_way < 0:
        wait_for_other(state, arm=arm, setup=setup)
        state.giving_way = arm
        return None
    other = 1 - arm
    if moving(state, arm) or (
        moving(state, other) and closing[other] > CLOSING_NOISE
    ):
        hold_here(frame, state, setup)
        state.outcome = Outcome.ARMS_BLOCKED
        return Phase.FAILED
    return None  # The arm that waits is still coming to rest.
