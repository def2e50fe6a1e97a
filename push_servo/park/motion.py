"""The markers' straight moves: minimum-jerk segments and waypoints.

Between pushes each marker moves along straight segments of the nominal
3-D reconstruction (the controller's own stereo model, left camera frame),
timed by a minimum-jerk profile. The waypoints are object-fixed points of
the box's top face (metric coordinates, mapped into the image by the top
face's homography, which needs no calibration), lifted to the nominal top
plane (``park.top_plane``).
"""

import numpy as np

from push_servo.park.frame import Frame
from push_servo.park.phases import ArmState, Phase, SupervisorState
from push_servo.park.top_plane import Plane, point_above
from push_servo.pushing.pushing_points import object_to_image
from push_servo.stereo.rig import StereoRig

_PEAK_SPEED = 1.875
"""A minimum-jerk segment's peak speed over its mean speed (15 / 8)."""


def min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk profile and its derivative for s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


def start_segment(
    arm: ArmState,
    *,
    start,
    end,
    clock: float,
    speed: float | None,
    min_time: float,
) -> None:
    """Starts ``arm``'s straight move from ``start`` to ``end`` at
    ``clock``, with a peak speed of ``speed`` (m/s), taking at least
    ``min_time`` (s); with ``speed`` None it takes ``min_time``."""
    distance = float(np.linalg.norm(np.asarray(end) - start))
    arm.p0 = np.asarray(start, float).copy()
    arm.p1 = np.asarray(end, float).copy()
    arm.t0 = clock
    arm.T = min_time
    if speed is not None:
        arm.T = max(min_time, _PEAK_SPEED * distance / speed)


def stagger(arms) -> None:
    """The move over to the next contacts (ABOVE), one arm after the
    other when an arm would end nearer where the other stands now than
    half the way the two will stand apart: that arm waits (its segment
    starts when the other's ends) while the other moves out of its place.
    Moving together, wide seeds 1010 and 1017 met arm on arm at 1.7-2.2
    kN: after a push on one face, the couple that followed sent one arm
    over the box to the far face and the other onto the first's place."""
    a, b = arms
    half = 0.5 * float(np.linalg.norm(a.p1 - b.p1))
    into_b = float(np.linalg.norm(a.p1 - b.p0))  # a's end from b's start
    into_a = float(np.linalg.norm(b.p1 - a.p0))
    if min(into_a, into_b) >= half:
        return
    first, second = (a, b) if into_a < into_b else (b, a)
    second.t0 = first.t0 + first.T


def segments_done(state: SupervisorState, *, margin: float) -> bool:
    """True once every arm's segment has ended ``margin`` s ago."""
    return all(state.clock >= a.t0 + a.T + margin for a in state.arms)


def desired_point(
    *, state: SupervisorState, arm: ArmState, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """The arm's desired marker position and velocity at time ``t``
    (nominal 3-D, left camera frame), continuous between updates: on its
    segment, or, in ``TURN`` and ``PUSH``, moving on from the last
    update's point with its velocity. Frozen while the features are lost.
    """
    dt = t - state.t_last
    if not state.enabled:
        dt = 0.0
    if state.phase in (Phase.PUSH, Phase.TURN):
        return arm.pd + arm.vd * dt, arm.vd
    clock = state.clock + dt
    T = max(arm.T, 1e-6)
    s, ds = min_jerk((clock - arm.t0) / T)
    if clock - arm.t0 >= T:
        ds = 0.0
    return arm.p0 + s * (arm.p1 - arm.p0), ds / T * (arm.p1 - arm.p0)


def behind_contact(arm: ArmState, *, behind: float) -> np.ndarray:
    """The object-fixed point ``behind`` metres behind the arm's contact
    point along its push direction (negative: into the face)."""
    return arm.point - behind * arm.inward


def waypoint(
    *,
    frame: Frame,
    rig: StereoRig,
    plane: Plane,
    q_obj,
    height: float = 0.0,
    up: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The nominal 3-D point ``height`` above the top face's object-fixed
    point ``q_obj`` (along ``up``, default the plane's normal), and that
    point's pixel.

    Straight above, not on the viewing ray: with a head looking down at a
    slant, a point on the ray lies ``height`` times the slant's tangent
    towards the camera (``top_plane.point_above``).
    """
    uv = object_to_image(H_IO=frame.H_IO, p=np.asarray(q_obj, float))
    above = point_above(rig=rig, plane=plane, uv=uv, height=height, up=up)
    return above, uv
