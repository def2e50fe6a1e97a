"""``PushSupervisor``: plans the push and sequences the two arms.

The supervisor turns P1's image-space pushing (the polar law and pusher
allocation) into desired tool-marker trajectories in P2's 3-D visual space,
which the adaptive torque controllers track. It sees only what the
controller may see: feature pixels, the controllers' own triangulated
marker positions and the nominal stereo model.

Phases (``Phase``):

- ``WAIT``: until the box (in both images) and both markers are seen;
  ``FAILED`` if that has not happened after ``wait_timeout``.
- Plan (at the first complete frame): the push direction of least
  Lyapunov cost among the pushable directions (P1 sec. 4, eq. 55-59,
  ``choose_push_direction``) whose pushed face looks towards the arms
  (the arms stand on that side of the box: the pushed face's outward
  normal, in the image, lies within ``arm_side_cone_deg`` of the direction
  from the box centre to the arms' markers). The pushing points (sec. 5)
  are latched in object-fixed coordinates and each is given to the arm
  whose marker is nearer. The top plane is fitted to the triangulated
  corners (``top_plane``).
- ``LIFT`` (pushes after the first), ``ABOVE``, ``DOWN``, ``CONTACT``:
  each marker moves in straight lines (in the nominal 3-D reconstruction,
  minimum-jerk timing): straight up by ``clearance`` from where the last
  push left it beside the box, to a point ``clearance`` above (along the
  top plane's normal) and ``standoff`` behind its pushing point, down to
  the top plane, then forward until the fingertip touches the face: the
  marker on the top plane at the pushing point's pixel, less the fingertip
  radius, plus a small ``preload``.
- ``PUSH``: each arm's desired marker point moves with its pusher's
  velocity from ``PusherAllocation`` (P1 eq. 5, 65-67), lifted from the left
  image to the top plane; its lead over the contact point (the pushing
  point, which moves with the box) is at most ``max_lead``, so the tool
  presses on the face and follows it. Two feedbacks keep the box to the
  unicycle model that P1's law and the planner's rollout assume (two
  pushers in sticking contact carry the box as a rigid extension of
  themselves, so the arms' own errors move it off that model):
  - slip (``k_slip``): the box's sideways motion along ``x_obj``, measured
    between frames from the top-face homographies
    (``pushing.lateral_slip``) and summed over the push, is taken back by
    moving both pushers along the face;
  - turn (``k_turn``): the commanded heading advances by the law's
    curvature ``omega / v`` times the box's measured forward progress; a
    lag of the box behind it advances each pusher by the lag times its
    lever arm.
- ``RETREAT``: once the image errors stay under ``rho_tol_px`` and
  ``phi_tol_deg`` for ``settle_time``, the markers back off ``retreat``
  from the face at push height; also
  when the push has stalled (no progress in ``rho`` or ``phi`` for
  ``stall_time``).
- ``DONE``, or ``FAILED`` after a stalled push or when no push is
  feasible.

Turn first (``turn_first``): when the rollout says that the push cannot
park the box (a start close to the goal with a large heading error has no
forward-only path with the pushers' turning radius), or when the turn would
be larger than ``turn_above_deg``, the arms first turn the box in place
with a couple (``pushing.box_rotation``) until its motion axis points at
the goal (``alpha_bar`` = 0; ``turn_to``). Each arm pushes the face that
looks towards it, one near the face's end nearer the arms and the other at
the middle of its face, the two pushes equal and opposite. ``ABOVE``,
``DOWN`` and ``CONTACT`` bring the fingertips to those faces, ``TURN``
carries the contact points round the box's centre (as seen at contact) at
``turn_rate_deg_s`` until the box has turned the planned angle to within
``turn_tol_deg``, and ``RETREAT`` backs them off; then the supervisor plans
the push from the new image (``LIFT`` first). P1 has no such move: it is
ours.

Two pushes (``max_pushes`` 2): when the rollout says that no single push
parks the box, the planner looks for an intermediate pose from which a
second push does (``pushing.push_plan``). The first push then aims at that
pose (the ``target_corners`` output, which ``PolarController`` follows) and
counts as done within ``intermediate_rho_tol_px`` and
``intermediate_phi_tol_deg`` (or when it stalls); the arms retreat and the
supervisor plans again from the new image, towards the goal.

When a feature is lost (box or a marker in either image) both arms hold
still (``enable`` = 0) and the phase clock stops; it resumes when the
features return (P2 sec. V).

The supervisor updates at the camera rate, just after the feature systems;
its desired positions are continuous in time between updates.
"""

import dataclasses as dc
import enum
import math

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from push_servo.park.top_plane import (
    Plane,
    fit_top_plane,
    lift_pixel,
    point_above,
)
from push_servo.pushing.box_rotation import (
    couple_contacts,
    heading_error,
    homography_after_zoom,
    rotated_point,
    turn_to_zero,
)
from push_servo.pushing.control_law import PolarGains, reference_point
from push_servo.pushing.lateral_slip import lateral_displacement
from push_servo.pushing.polar_state import (
    apply_homography,
    object_frame_in_image,
    object_homography,
    wrap_angle,
)
from push_servo.pushing.push_direction import choose_push_direction
from push_servo.pushing.push_plan import plan_two_pushes
from push_servo.pushing.push_prediction import choose_predicted_direction
from push_servo.pushing.pushing_points import object_to_image
from push_servo.scene.scenario import ParkConfig
from push_servo.stereo.rig import StereoRig
from push_servo.stereo.visual_space import (
    VirtualCameras,
    to_visual_frame,
    visual_position,
)


class Phase(enum.IntEnum):
    WAIT = 0
    ABOVE = 1
    DOWN = 2
    CONTACT = 3
    PUSH = 4
    RETREAT = 5
    DONE = 6
    FAILED = 7
    LIFT = 8
    TURN = 9


def polar_gains(config: ParkConfig) -> PolarGains:
    """The P1 law's gains of a park configuration."""
    return PolarGains(
        k_rho=config.k_rho,
        k_alpha=config.k_alpha,
        k_phi=config.k_phi,
        terminal_rho=config.terminal_rho_px,
    )


def pusher_leads(*, leads, turn_leads, turn, r_x, max_lead, equal=True):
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
        equal: use the common part for both (else each its own lead).

    Returns:
        ``(applied leads, turning parts applied)``, one entry per pusher.
    """
    base = np.asarray(leads, float) - np.asarray(turn_leads, float)
    if equal:
        base = np.full(base.shape, base.mean())
    capped = np.minimum(base, max_lead)
    applied = np.minimum(base + turn * np.asarray(r_x, float), max_lead)
    return applied, applied - capped


def min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk profile and its derivative for s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


def arms_side_predicate(
    *,
    H_IO: np.ndarray,
    p_arms: np.ndarray,
    cone_deg: float,
    max_cross: float | None = None,
):
    """A ``reachable(y_obj, p_left, p_right)`` predicate: the pushed face
    (outward normal -y) looks towards the arms' markers in the image.

    With ``max_cross``, the pushing points must also be shared between the
    arms without one reaching across to the other's side: along the image
    line from one marker to the other (at -1/2 and +1/2, the midpoint at
    0), the outer point of each side lies at most ``max_cross`` beyond the
    midpoint. Two points both far on one arm's side send the other arm
    across it (campaign seeds 1 and 2 with two pushes: the arms collided).
    """
    G = object_to_image(H_IO=H_IO, p=np.zeros(2))
    towards = np.mean(p_arms, axis=0) - G
    towards /= np.linalg.norm(towards)
    cos_cone = math.cos(math.radians(cone_deg))
    mid = np.mean(p_arms, axis=0)
    axis = np.asarray(p_arms[0], float) - p_arms[1]

    def reachable(*, y_obj, p_left=None, p_right=None, **_):
        _, y_img = object_frame_in_image(H_IO=H_IO, y_obj=np.asarray(y_obj))
        if float(-y_img @ towards) < cos_cone:
            return False
        if max_cross is None or p_left is None or p_right is None:
            return True
        uv = object_to_image(H_IO=H_IO, p=np.stack([p_left, p_right]))
        s = (uv - mid) @ axis / float(axis @ axis)
        return bool(s.max() >= -max_cross and s.min() <= max_cross)

    return reachable


# Layout of the per-arm state: segment start, end (3 each), t0, duration;
# push point (3); desired velocity (3); assigned pusher (0 left, 1 right);
# the turning part of the lead applied at the last update (m); the arm's
# contact point and inward push direction (object coordinates, m).
_ARM = dict(
    p0=slice(0, 3),
    p1=slice(3, 6),
    t0=6,
    T=7,
    pd=slice(8, 11),
    vd=slice(11, 14),
    pusher=14,
    turn_lead=15,
    point=slice(16, 18),
    inward=slice(18, 20),
)
_ARM_SIZE = 20
# Global state: phase, phase clock, clock at the last update, plane n (3),
# d, settle timer, plan (7), enabled, y3 (3), time of the last update,
# the commanded image heading of the box (integral of omega), the plan's
# prediction [converges, position error, yaw error (deg), time], the
# box's image centre at the last update, the image scale (zoom) of the
# target transfer when the top plane was fitted, the stall monitor [time
# without progress, best rho (px), best |phi| (rad), stalled], the top
# face's homography at the last push update (row-major), the sideways slip
# summed over the push (m) and the zoom that homography was seen with, the
# corners of the current push's intermediate pose in the image (a plan of
# two pushes), 1 while pushing towards it, the number of pushes planned,
# the phase clock when the push (or turn) began; for the turn first: 1
# while turning, 1 once turned, its sense (+1 / -1, object frame), phi_bar
# at its start, the top face's homography at contact (row-major), the
# commanded angle, the planned angle (rad), the sign of d phi / d angle
# and the target transfer at contact (row-major; identity without one).
_G = dict(
    phase=0,
    clock=1,
    plane_n=slice(2, 5),
    plane_d=5,
    settle=6,
    plan=slice(7, 14),
    enabled=14,
    y3=slice(15, 18),
    t_last=18,
    theta_ref=19,
    prediction=slice(20, 24),
    G_last=slice(24, 26),
    plane_scale=26,
    stall=slice(27, 31),
    H_last=slice(31, 40),
    slip=40,
    slip_zoom=41,
    stage_target=slice(42, 50),
    staged=50,
    pushes=51,
    push_t0=52,
    turning=53,
    turned=54,
    turn_sense=55,
    turn_phi0=56,
    turn_H0=slice(57, 66),
    turn_angle=66,
    turn_target=67,
    turn_slope=68,
    turn_T0=slice(69, 78),
)
_G_SIZE = 78


@dc.dataclass
class SupervisorModels:
    """What the supervisor is given: nominal models, no calibration."""

    rig: StereoRig
    cameras: VirtualCameras
    target_corners: np.ndarray
    box_size: tuple[float, float]


class PushSupervisor(LeafSystem):
    """Plans the push and sequences the arms (see the module docstring).

    .. pydrake_system::

        name: PushSupervisor
        input_ports:
        - box_corners_left
        - box_valid_left
        - box_corners_right
        - box_valid_right
        - marker_pixel_{arm} (one per arm)
        - marker_valid_{arm}
        - p_ClT_{arm}
        - polar_state
        - object_velocity
        - pushing_points
        - object_frame
        - tool_velocity_left
        - tool_velocity_right
        - target_transfer (optional)
        output_ports:
        - plan
        - prediction
        - target_corners
        - pushes
        - tool_left
        - tool_right
        - X_sd_{arm}
        - Xdot_sd_{arm}
        - enable_{arm}
        - phase

    ``target_transfer`` (optional, ``perception.fiducials``): the map of
    target-image pixels into the current image when the zoom changes; the
    plan then uses the mapped target, and the stored 3-D points (waypoints,
    desired points, top plane) are re-expressed when the zoom changes, as
    the nominal 3-D reconstruction of the same table changes with it
    (``_follow_zoom``).

    ``tool_left`` / ``tool_right`` route the markers of the arms that push
    the left and right pushing points to ``PusherAllocation``, whose
    ``tool_velocity_left`` / ``_right`` come back.
    """

    def __init__(
        self,
        *,
        arms: tuple[str, str],
        models: SupervisorModels,
        config: ParkConfig,
        period: float,
        offset: float,
    ):
        super().__init__()
        self.set_name("push_supervisor")
        self._arms = tuple(arms)
        self._models = models
        self._config = config
        self._period = period
        self._gains = polar_gains(config)
        self._in = {}
        for side in ("left", "right"):
            self._in[f"box_corners_{side}"] = self.DeclareVectorInputPort(
                f"box_corners_{side}", 8
            )
            self._in[f"box_valid_{side}"] = self.DeclareVectorInputPort(
                f"box_valid_{side}", 1
            )
        for arm in self._arms:
            for name, size in (
                ("marker_pixel", 2),
                ("marker_valid", 1),
                ("p_ClT", 3),
            ):
                key = f"{name}_{arm}"
                self._in[key] = self.DeclareVectorInputPort(key, size)
        for name, size in (
            ("polar_state", 3),
            ("object_velocity", 2),
            ("pushing_points", 4),
            ("object_frame", 6),
            ("tool_velocity_left", 2),
            ("tool_velocity_right", 2),
            ("target_transfer", 9),
        ):
            self._in[name] = self.DeclareVectorInputPort(name, size)

        self._global = self.DeclareDiscreteState(_G_SIZE)
        self._arm_state = {
            arm: self.DeclareDiscreteState(_ARM_SIZE) for arm in self._arms
        }
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=offset, update=self._update
        )
        state = {self.xd_ticket(), self.time_ticket()}
        self.DeclareVectorOutputPort(
            "plan", 7, self._calc_plan, prerequisites_of_calc=state
        )
        self.DeclareVectorOutputPort(
            "phase", 1, self._calc_phase, prerequisites_of_calc=state
        )
        self.DeclareVectorOutputPort(
            "prediction",
            4,
            self._calc_prediction,
            prerequisites_of_calc=state,
        )
        self.DeclareVectorOutputPort(
            "target_corners",
            8,
            self._calc_target_corners,
            prerequisites_of_calc={
                self.xd_ticket(),
                self.input_port_ticket(self._in["target_transfer"].get_index()),
            },
        )
        self.DeclareVectorOutputPort(
            "pushes",
            1,
            lambda context, output: output.SetFromVector(
                [
                    context.get_discrete_state(self._global).get_value()[
                        _G["pushes"]
                    ]
                ]
            ),
            prerequisites_of_calc=state,
        )
        markers = {
            self.input_port_ticket(self._in[f"marker_pixel_{arm}"].get_index())
            for arm in self._arms
        }
        for pusher, side in enumerate(("left", "right")):
            self.DeclareVectorOutputPort(
                f"tool_{side}",
                2,
                self._make_tool_calc(pusher),
                prerequisites_of_calc=state | markers,
            )
        for arm in self._arms:
            self.DeclareVectorOutputPort(
                f"X_sd_{arm}",
                3,
                self._make_desired_calc(arm, velocity=False),
                prerequisites_of_calc=state,
            )
            self.DeclareVectorOutputPort(
                f"Xdot_sd_{arm}",
                3,
                self._make_desired_calc(arm, velocity=True),
                prerequisites_of_calc=state,
            )
            self.DeclareVectorOutputPort(
                f"enable_{arm}",
                1,
                self._calc_enable,
                prerequisites_of_calc=state,
            )

    # -- helpers -----------------------------------------------------------

    def _eval(self, context, name):
        return np.asarray(self._in[name].Eval(context), float)

    def _visual(self, p_Cl):
        cameras = self._models.cameras
        return visual_position(
            cameras=cameras, p_VQ=to_visual_frame(cameras=cameras, p_ClQ=p_Cl)
        )

    def _plane(self, g) -> Plane:
        return Plane(n=g[_G["plane_n"]], d=float(g[_G["plane_d"]]))

    def _transfer(self, context):
        """``H_CT`` (3x3) if ``target_transfer`` is connected, else None."""
        port = self._in["target_transfer"]
        if not port.HasValue(context):
            return None
        return np.asarray(port.Eval(context), float).reshape(3, 3)

    def _target_corners(self, context):
        """The target corners, mapped into the current image if needed."""
        corners = np.asarray(self._models.target_corners, float)
        H = self._transfer(context)
        if H is None:
            return corners
        return apply_homography(H=H, p=corners.reshape(4, 2))

    def _zoom(self, context) -> float:
        H = self._transfer(context)
        if H is None:
            return 1.0
        return math.sqrt(abs(np.linalg.det(H[:2, :2]))) / H[2, 2]

    def _follow_zoom(self, context, g, arm_state) -> None:
        """Re-expresses the stored 3-D points after a zoom.

        The nominal stereo model triangulates with fixed focal lengths: when
        both cameras zoom by ``k`` the disparities grow by ``k``, so every
        reconstructed point (marker, corners) keeps its ``x, y`` and has its
        depth divided by ``k``, in the left camera's frame (the principal
        point stays). The waypoints, the desired points and the top plane
        are mapped the same way, so that they stay where they were on the
        table; ``k`` is the change of the measured transfer's scale.
        """
        if g[_G["plane_scale"]] <= 0.0:
            return  # No plan (nor plane) yet.
        zoom = self._zoom(context)
        k = zoom / g[_G["plane_scale"]]
        if abs(k - 1.0) <= 1e-4:
            return
        S = np.array([1.0, 1.0, 1.0 / k])
        for a in arm_state.values():
            for key in ("p0", "p1", "pd", "vd"):
                a[_ARM[key]] = a[_ARM[key]] * S
        # n . p = d with p = S^-1 p': the plane's normal becomes S^-1 n.
        n = g[_G["plane_n"]] / S
        norm = np.linalg.norm(n)
        g[_G["plane_n"]] = n / norm
        g[_G["plane_d"]] = g[_G["plane_d"]] / norm
        g[_G["plane_scale"]] = zoom

    def _fit_plane(self, context, g) -> None:
        plane, _ = fit_top_plane(
            rig=self._models.rig,
            corners_left=self._eval(context, "box_corners_left"),
            corners_right=self._eval(context, "box_corners_right"),
        )
        g[_G["plane_n"]] = plane.n
        g[_G["plane_d"]] = plane.d
        g[_G["plane_scale"]] = self._zoom(context)

    def _features_ok(self, context) -> bool:
        names = ["box_valid_left", "box_valid_right"] + [
            f"marker_valid_{arm}" for arm in self._arms
        ]
        return all(self._eval(context, n)[0] > 0.5 for n in names)

    def _desired(self, context, arm):
        """Desired marker position and velocity (nominal 3-D, Cl frame)."""
        g = context.get_discrete_state(self._global).get_value()
        a = context.get_discrete_state(self._arm_state[arm]).get_value()
        phase = Phase(int(g[_G["phase"]]))
        dt = context.get_time() - g[_G["t_last"]]
        if g[_G["enabled"]] < 0.5:
            dt = 0.0
        if phase in (Phase.PUSH, Phase.TURN):
            return a[_ARM["pd"]] + a[_ARM["vd"]] * dt, a[_ARM["vd"]]
        clock = g[_G["clock"]] + dt
        T = max(a[_ARM["T"]], 1e-6)
        s, ds = min_jerk((clock - a[_ARM["t0"]]) / T)
        if clock - a[_ARM["t0"]] >= T:
            ds = 0.0
        p0, p1 = a[_ARM["p0"]], a[_ARM["p1"]]
        return p0 + s * (p1 - p0), ds / T * (p1 - p0)

    def _make_desired_calc(self, arm, *, velocity):
        def calc(context, output):
            p, pdot = self._desired(context, arm)
            if not np.all(np.isfinite(p)) or not np.any(p):
                output.SetFromVector(np.zeros(3))
                return
            if not velocity:
                output.SetFromVector(self._visual(p))
                return
            h = 1e-4
            output.SetFromVector(
                (self._visual(p + h * pdot) - self._visual(p - h * pdot))
                / (2 * h)
            )

        return calc

    def _make_tool_calc(self, pusher):
        def calc(context, output):
            for arm in self._arms:
                a = context.get_discrete_state(self._arm_state[arm])
                if int(a.get_value()[_ARM["pusher"]]) == pusher:
                    output.SetFromVector(
                        self._eval(context, f"marker_pixel_{arm}")
                    )
                    return
            output.SetFromVector(np.zeros(2))

        return calc

    def _calc_plan(self, context, output):
        g = context.get_discrete_state(self._global).get_value()
        output.SetFromVector(g[_G["plan"]])

    def _stage_target(self, context, g):
        """The corners the current push aims at, in the current image."""
        if g[_G["staged"]] > 0.5:
            return np.asarray(g[_G["stage_target"]]).reshape(4, 2)
        return self._target_corners(context)

    def _calc_target_corners(self, context, output):
        g = context.get_discrete_state(self._global).get_value()
        output.SetFromVector(self._stage_target(context, g).ravel())

    def _calc_prediction(self, context, output):
        g = context.get_discrete_state(self._global).get_value()
        output.SetFromVector(g[_G["prediction"]])

    def _calc_phase(self, context, output):
        g = context.get_discrete_state(self._global).get_value()
        output.SetFromVector([g[_G["phase"]]])

    def _calc_enable(self, context, output):
        g = context.get_discrete_state(self._global).get_value()
        phase = Phase(int(g[_G["phase"]]))
        on = g[_G["enabled"]] > 0.5 and phase not in (Phase.WAIT,)
        output.SetFromVector([1.0 if on else 0.0])

    # -- the update --------------------------------------------------------

    def _update(self, context, discrete_state):
        g = np.array(context.get_discrete_state(self._global).get_value())
        arm_state = {
            arm: np.array(
                context.get_discrete_state(self._arm_state[arm]).get_value()
            )
            for arm in self._arms
        }
        t = context.get_time()
        ok = self._features_ok(context)
        phase = Phase(int(g[_G["phase"]]))
        # Advance the phase clock only while the features are seen.
        if g[_G["enabled"]] > 0.5:
            g[_G["clock"]] += t - g[_G["t_last"]]
        g[_G["t_last"]] = t
        g[_G["enabled"]] = 1.0 if ok else 0.0
        clock = g[_G["clock"]]
        if phase != Phase.WAIT:
            self._follow_zoom(context, g, arm_state)
        first = g[_G["pushes"]] == 0 and g[_G["turned"]] < 0.5
        if (
            phase == Phase.WAIT
            and first
            and not ok
            and t > self._config.wait_timeout
        ):
            phase = Phase.FAILED  # Never saw the box and both markers.
        elif ok:
            if phase == Phase.WAIT:
                phase = self._plan(context, g, arm_state)
            elif phase in (
                Phase.LIFT,
                Phase.ABOVE,
                Phase.DOWN,
                Phase.CONTACT,
            ):
                if all(
                    clock >= a[_ARM["t0"]] + a[_ARM["T"]] + 0.3
                    for a in arm_state.values()
                ):
                    phase = self._next_move(context, g, arm_state, phase)
            elif phase == Phase.PUSH:
                phase = self._push(context, g, arm_state)
            elif phase == Phase.TURN:
                phase = self._turn(context, g, arm_state)
            elif phase == Phase.RETREAT:
                if all(
                    clock >= a[_ARM["t0"]] + a[_ARM["T"]]
                    for a in arm_state.values()
                ):
                    stalled = g[_G["stall"]][3] > 0.5
                    if g[_G["turning"]] > 0.5:
                        # Turned (or as near as it got): plan the push.
                        g[_G["turning"]] = 0.0
                        g[_G["turned"]] = 1.0
                        g[_G["stall"]] = 0.0
                        g[_G["settle"]] = 0.0
                        phase = Phase.WAIT
                    elif g[_G["staged"]] > 0.5:
                        # At the intermediate pose (or as near as it got):
                        # plan the push to the goal from the new image.
                        g[_G["staged"]] = 0.0
                        g[_G["stall"]] = 0.0
                        g[_G["settle"]] = 0.0
                        phase = Phase.WAIT
                    else:
                        phase = Phase.FAILED if stalled else Phase.DONE
        g[_G["phase"]] = float(phase)
        discrete_state.get_mutable_vector(self._global).SetFromVector(g)
        for arm in self._arms:
            discrete_state.get_mutable_vector(
                self._arm_state[arm]
            ).SetFromVector(arm_state[arm])
        return EventStatus.Succeeded()

    def _segment(self, a, *, start, end, clock, speed):
        a[_ARM["p0"]] = start
        a[_ARM["p1"]] = end
        a[_ARM["t0"]] = clock
        distance = float(np.linalg.norm(np.asarray(end) - start))
        a[_ARM["T"]] = max(0.5, 1.875 * distance / speed)

    def _target(self, context, g, *, q_obj, height=0.0):
        """The nominal 3-D point above object-fixed top-face point q_obj.

        The object coordinates are metric (the box's nominal size), and the
        homography of the current corners maps them into the image exactly
        (no calibration); the pixel is lifted to the nominal top plane, and
        the point is ``height`` above that along the plane's normal
        (``point_above``; a point on the viewing ray put the waypoint
        ``clearance`` above the standoff point over the box: campaign seeds
        1 and 5).
        """
        corners = self._eval(context, "box_corners_left").reshape(4, 2)
        H_IO = object_homography(corners=corners, size=self._models.box_size)
        uv = object_to_image(H_IO=H_IO, p=np.asarray(q_obj, float))
        above = point_above(
            rig=self._models.rig, plane=self._plane(g), uv=uv, height=height
        )
        return above, uv

    def _arm_point(self, g, a, *, behind):
        """Object-fixed point ``behind`` metres behind the arm's contact
        point along its push direction (negative: into the face)."""
        return a[_ARM["point"]] - behind * a[_ARM["inward"]]

    def _plan(self, context, g, arm_state) -> Phase:
        models, config = self._models, self._config
        corners = self._eval(context, "box_corners_left").reshape(4, 2)
        H_IO = object_homography(corners=corners, size=models.box_size)
        p_arms = np.array(
            [self._eval(context, f"marker_pixel_{arm}") for arm in self._arms]
        )
        target = self._target_corners(context)
        # The pushing rules and the arms' side, the same for every push.
        rules = dict(
            gains=self._gains,
            size=models.box_size,
            mu=config.mu,
            delta_gamma=math.radians(config.delta_gamma_deg),
            max_lever=config.max_pusher_lever or None,
        )

        def reachable(H):
            return arms_side_predicate(
                H_IO=H,
                p_arms=p_arms,
                cone_deg=config.arm_side_cone_deg,
                max_cross=config.arm_max_cross or None,
            )

        choice = choose_push_direction(
            corners=corners,
            target_corners=target,
            reachable=reachable(H_IO),
            **rules,
        )
        if not choice.feasible or choice.pushing is None:
            g[_G["plan"]] = [-1.0] + [math.nan] * 6
            return Phase.FAILED
        y_obj = choice.y_obj
        p_obj = np.stack([choice.pushing.p_left, choice.pushing.p_right])
        g[_G["prediction"]] = math.nan
        if config.predict:
            predicted = choose_predicted_direction(
                choice=choice,
                corners=corners,
                target_corners=target,
                lever=config.omega_lever,
                reference=config.reference,
                **rules,
            )
            two = None
            if (
                predicted is not None
                and not predicted.prediction.converges
                and g[_G["pushes"]] + 1 < config.max_pushes
            ):
                two = plan_two_pushes(
                    corners=corners,
                    target_corners=target,
                    reachable=reachable,
                    lever=config.omega_lever,
                    reference=config.reference,
                    **rules,
                )
            if two is not None:
                # Push to the intermediate pose first; the prediction kept
                # is the second push's (the one that parks the box).
                y_obj, p_obj = two.first.y_obj, two.first.pushing_obj
                pred = two.second.prediction
                g[_G["stage_target"]] = two.intermediate_corners.ravel()
                g[_G["staged"]] = 1.0
            elif predicted is not None:
                y_obj, p_obj = predicted.y_obj, predicted.pushing_obj
                pred = predicted.prediction
            if predicted is not None:
                g[_G["prediction"]] = [
                    float(pred.converges),
                    pred.position_error,
                    pred.yaw_error_deg,
                    pred.time,
                ]
        couple = None
        if (
            config.turn_first
            and g[_G["turned"]] < 0.5
            and g[_G["pushes"]] == 0
            and predicted is not None
        ):
            couple = self._couple(
                context,
                g,
                H_IO=H_IO,
                p_arms=p_arms,
                target=target,
                y_obj=y_obj,
                converges=predicted.prediction.converges,
            )
        if couple is None:
            g[_G["pushes"]] += 1
        g[_G["plan"]] = np.concatenate([[1.0], y_obj, p_obj.ravel()])
        self._fit_plane(context, g)
        # Give each pushing point to the nearer arm (in the image).
        p_img = object_to_image(H_IO=H_IO, p=p_obj)
        straight = np.linalg.norm(p_img[0] - p_arms[0]) + np.linalg.norm(
            p_img[1] - p_arms[1]
        )
        crossed = np.linalg.norm(p_img[1] - p_arms[0]) + np.linalg.norm(
            p_img[0] - p_arms[1]
        )
        order = (0, 1) if straight <= crossed else (1, 0)
        for arm, pusher in zip(self._arms, order, strict=True):
            a = arm_state[arm]
            a[_ARM["pusher"]] = pusher
            a[_ARM["point"]] = p_obj[pusher]
            a[_ARM["inward"]] = y_obj
        if couple is not None:
            # Turn the box first (phase TURN), then plan again.
            g[_G["turning"]] = 1.0
            g[_G["turn_phi0"]] = math.nan
            g[_G["turn_angle"]] = 0.0
            for i, arm in enumerate(self._arms):
                arm_state[arm][_ARM["point"]] = couple.points[i]
                arm_state[arm][_ARM["inward"]] = couple.inward[i]
        # After a push (or a turn) the fingertips are beside the box, at
        # push height: they rise straight up first (LIFT), so that the way
        # to another face passes above the box.
        lift = g[_G["pushes"]] > 1 or g[_G["turned"]] > 0.5
        for arm in self._arms:
            a = arm_state[arm]
            start = self._eval(context, f"p_ClT_{arm}")
            if lift:
                end = start + config.clearance * self._plane(g).n
            else:
                end, _ = self._target(
                    context,
                    g,
                    q_obj=self._arm_point(
                        g, a, behind=config.fingertip_radius + config.standoff
                    ),
                    height=config.clearance,
                )
            self._segment(
                a,
                start=start,
                end=end,
                clock=g[_G["clock"]],
                speed=config.approach_speed,
            )
        return Phase.LIFT if lift else Phase.ABOVE

    def _next_move(self, context, g, arm_state, phase) -> Phase:
        config = self._config
        for arm in self._arms:
            a = arm_state[arm]
            height = 0.0
            if phase == Phase.LIFT:
                behind = config.fingertip_radius + config.standoff
                speed = config.approach_speed
                height = config.clearance
            elif phase == Phase.ABOVE:
                behind = config.fingertip_radius + config.standoff
                speed = config.approach_speed
            elif phase == Phase.DOWN:
                behind = config.fingertip_radius - config.preload
                speed = config.contact_speed
            else:
                a[_ARM["pd"]] = a[_ARM["p1"]]
                a[_ARM["vd"]] = 0.0
                a[_ARM["turn_lead"]] = 0.0
                g[_G["theta_ref"]] = self._heading(context)
                g[_G["G_last"]] = self._eval(context, "object_frame")[0:2]
                g[_G["H_last"]] = self._homography(context).ravel()
                g[_G["slip"]] = 0.0
                g[_G["slip_zoom"]] = self._zoom(context)
                g[_G["push_t0"]] = g[_G["clock"]]
                g[_G["turn_H0"]] = g[_G["H_last"]]
                T0 = self._transfer(context)
                g[_G["turn_T0"]] = (np.eye(3) if T0 is None else T0).ravel()
                g[_G["stall"]] = 0.0
                g[_G["settle"]] = 0.0
                continue
            end, _ = self._target(
                context,
                g,
                q_obj=self._arm_point(g, a, behind=behind),
                height=height,
            )
            self._segment(
                a,
                start=a[_ARM["p1"]],
                end=end,
                clock=g[_G["clock"]],
                speed=speed,
            )
        if phase == Phase.LIFT:
            return Phase.ABOVE
        if phase == Phase.CONTACT and g[_G["turning"]] > 0.5:
            return Phase.TURN
        return Phase(int(phase) + 1)

    def _heading(self, context) -> float:
        """The image heading of the box's motion axis ``y`` (rad,
        counter-clockwise seen from above, as ``omega``)."""
        y = self._eval(context, "object_frame")[2:4]
        return math.atan2(-y[1], y[0])

    def _turn_error(self, context, g) -> float:
        """Advances the commanded heading and returns how far the box lags
        it (rad, at most ``max_turn_lag_deg``).

        The heading advances by the commanded curvature ``omega / v`` times
        the distance the box's centre actually moved forward (along ``y``,
        in the image), not by ``omega dt``: a box that has not yet started
        to slide is not turned on its own (which would pivot it about a
        pusher), and a box that moves slower than commanded turns along
        the commanded path.
        """
        v, omega = self._eval(context, "object_velocity")
        frame = self._eval(context, "object_frame")
        G, y = frame[0:2], frame[2:4]
        step = G - g[_G["G_last"]]
        g[_G["G_last"]] = G
        forward = float(step @ y) if np.all(np.isfinite(step)) else 0.0
        turn = 0.0
        if v > 0.0 and forward > 0.0 and np.isfinite(omega):
            turn = omega / v * forward
        heading = self._heading(context)
        ref = g[_G["theta_ref"]] + turn
        lag = math.radians(self._config.max_turn_lag_deg)
        error = float(np.clip(wrap_angle(angle=ref - heading), -lag, lag))
        g[_G["theta_ref"]] = heading + error
        return error

    def _homography(self, context) -> np.ndarray:
        """``H_IO`` of the current left-image corners (metric object)."""
        corners = self._eval(context, "box_corners_left").reshape(4, 2)
        return object_homography(corners=corners, size=self._models.box_size)

    def _slip(self, context, g) -> float:
        """Adds the box's sideways motion since the last update to the
        push's summed slip and returns the sum (m, along ``x_obj``).

        Frames across a zoom are skipped: the image moves, the box may not.
        """
        H_now = self._homography(context)
        zoom = self._zoom(context)
        if abs(zoom / g[_G["slip_zoom"]] - 1.0) <= 1e-4:
            plan = g[_G["plan"]]
            g[_G["slip"]] += lateral_displacement(
                H_prev=g[_G["H_last"]].reshape(3, 3),
                H_now=H_now,
                y_obj=plan[1:3],
                p_ref=reference_point(
                    plan=plan, reference=self._config.reference
                ),
            )
        g[_G["H_last"]] = H_now.ravel()
        g[_G["slip_zoom"]] = zoom
        return float(g[_G["slip"]])

    def _stalled(self, g, state) -> bool:
        """True once neither rho nor |phi| has improved (by 0.5 px or 0.2
        deg) for ``stall_time`` s: the forward-only law has run out of
        room (v ~ 0 with an error left); the arms then retreat and the
        supervisor ends in FAILED."""
        stall = g[_G["stall"]]
        if not np.all(np.isfinite(state)):
            return False
        rho, phi = float(state[0]), abs(float(state[2]))
        if stall[1] == 0.0 or rho < stall[1] - 0.5:
            stall[1] = rho
            stall[0] = 0.0
        if stall[2] == 0.0 or phi < stall[2] - math.radians(0.2):
            stall[2] = phi
            stall[0] = 0.0
        stall[0] += self._period
        if stall[0] >= self._config.stall_time:
            stall[3] = 1.0
        g[_G["stall"]] = stall
        return bool(stall[3] > 0.5)

    def _retreat(self, context, g, arm_state) -> Phase:
        """Starts the markers' way straight back from the faces."""
        config = self._config
        for arm in self._arms:
            a = arm_state[arm]
            end, _ = self._target(
                context,
                g,
                q_obj=self._arm_point(
                    g, a, behind=config.fingertip_radius + config.retreat
                ),
                # Straight back at push height: rising while the fingertip
                # still touches the face dragged the box by 1-1.6 cm
                # (campaign seeds 14, 16, 20).
                height=0.0,
            )
            self._segment(
                a,
                start=a[_ARM["pd"]],
                end=end,
                clock=g[_G["clock"]],
                speed=config.approach_speed,
            )
        return Phase.RETREAT

    def _couple(self, context, g, *, H_IO, p_arms, target, y_obj, converges):
        """The turn first, if one is wanted: its faces and points
        (``pushing.box_rotation``), with its angle, sense and the sign of
        ``d phi_bar / d angle`` stored in ``g``. None when the push is
        predicted to park and the turn would be under ``turn_above_deg``,
        when it would be under ``turn_tol_deg``, or when no pair of faces
        looks at the two arms.
        """
        config, size = self._config, self._models.box_size
        component = {"facing_goal": 1, "goal_heading": 2}[config.turn_to]
        angle, slope = turn_to_zero(
            H_IO=H_IO,
            target_corners=target,
            size=size,
            y_obj=y_obj,
            component=component,
        )
        degrees = abs(math.degrees(angle))
        wanted = not converges or (
            config.turn_above_deg > 0.0 and degrees > config.turn_above_deg
        )
        if not wanted or degrees < config.turn_tol_deg:
            return None
        sense = 1 if angle > 0.0 else -1
        couple = couple_contacts(
            H_IO=H_IO,
            size=size,
            p_arms=p_arms,
            sense=sense,
            corner_margin=config.turn_corner_margin,
            front_offset=config.turn_front_offset,
        )
        if couple is not None:
            g[_G["turn_sense"]] = sense
            g[_G["turn_target"]] = abs(angle)
            g[_G["turn_slope"]] = slope
        return couple

    def _turn(self, context, g, arm_state) -> Phase:
        """TURN: both pushers carry their contact points round the box's
        centre as it was at contact (the top face's homography then), so
        that the two opposite pushes also hold the box in place. The
        commanded angle grows at ``turn_rate_deg_s`` up to the planned
        turn, and never more than ``turn_lead_deg`` ahead
        of the box's measured turn; the pushers follow that angle, not
        the box, so a box that runs ahead is not chased. They press
        ``turn_press`` into the faces. The box's turn is measured by the
        change of ``phi_bar``. Done when it stays within ``turn_tol_deg``
        of the planned angle (or beyond) for ``settle_time``, or stops
        growing for ``stall_time``."""
        config, size = self._config, self._models.box_size
        target = self._stage_target(context, g)
        phi = heading_error(
            corners=self._eval(context, "box_corners_left"),
            target_corners=target,
            size=size,
        )
        if not np.isfinite(g[_G["turn_phi0"]]):
            g[_G["turn_phi0"]] = phi
        sense = int(g[_G["turn_sense"]])
        goal = g[_G["turn_target"]]
        turned = (phi - g[_G["turn_phi0"]]) * g[_G["turn_slope"]] * sense
        tol = math.radians(config.turn_tol_deg)
        g[_G["settle"]] = (
            g[_G["settle"]] + self._period if turned > goal - tol else 0.0
        )
        stalled = self._stalled(g, np.array([1e6, 0.0, goal - turned]))
        if g[_G["settle"]] >= config.settle_time or stalled:
            g[_G["stall"]] = 0.0
            return self._retreat(context, g, arm_state)
        last = g[_G["turn_angle"]]
        angle = max(
            last,
            min(
                goal,
                last + math.radians(config.turn_rate_deg_s) * self._period,
                turned + math.radians(config.turn_lead_deg),
            ),
        )
        g[_G["turn_angle"]] = angle
        H0 = g[_G["turn_H0"]].reshape(3, 3)
        T_now = self._transfer(context)
        if T_now is not None:
            # The cameras may have zoomed since contact.
            H0 = homography_after_zoom(
                H_IO=H0, T_then=g[_G["turn_T0"]].reshape(3, 3), T_now=T_now
            )
        press = config.fingertip_radius - config.turn_press
        for arm in self._arms:
            a = arm_state[arm]
            q = rotated_point(
                p_obj=self._arm_point(g, a, behind=press), angle=sense * angle
            )
            uv = object_to_image(H_IO=H0, p=q)
            new = point_above(
                rig=self._models.rig, plane=self._plane(g), uv=uv, height=0.0
            )
            current = a[_ARM["pd"]] + a[_ARM["vd"]] * self._period
            a[_ARM["pd"]] = current
            a[_ARM["vd"]] = (new - current) / self._period
        return Phase.TURN

    def _push(self, context, g, arm_state) -> Phase:
        config, rig = self._config, self._models.rig
        plane = self._plane(g)
        state = self._eval(context, "polar_state")
        rho_tol, phi_tol = config.rho_tol_px, config.phi_tol_deg
        if g[_G["staged"]] > 0.5:
            rho_tol = config.intermediate_rho_tol_px
            phi_tol = config.intermediate_phi_tol_deg
        done = (
            np.all(np.isfinite(state))
            and state[0] < rho_tol
            and abs(math.degrees(state[2])) < phi_tol
        )
        g[_G["settle"]] = g[_G["settle"]] + self._period if done else 0.0
        stalled = self._stalled(g, state)
        if g[_G["settle"]] >= config.settle_time or stalled:
            return self._retreat(context, g, arm_state)
        # Sideways slip is taken back by moving both pushers along the face
        # (x_obj), so the box keeps to the unicycle model the law assumes.
        plan = g[_G["plan"]]
        x_obj = np.array([plan[2], -plan[1]])
        slip_speed = -config.k_slip * self._slip(context, g)
        pushes = {}
        for arm in self._arms:
            a = arm_state[arm]
            side = ("left", "right")[int(a[_ARM["pusher"]])]
            uv_dot = self._eval(context, f"tool_velocity_{side}")
            speed = np.linalg.norm(uv_dot)
            if speed > config.max_push_speed_px:
                uv_dot = uv_dot * config.max_push_speed_px / speed
            # The desired point moves with the pusher's velocity (P1 eq.
            # 66-67), lifted to the top plane; its lead over the contact
            # point (on the face, moving with the box) is at most max_lead
            # along the push direction and max_side_lead across it, so the
            # tool presses on the face and follows it.
            contact, uv = self._target(
                context,
                g,
                q_obj=self._arm_point(g, a, behind=config.fingertip_radius),
            )
            ahead, _ = self._target(
                context,
                g,
                q_obj=self._arm_point(
                    g, a, behind=config.fingertip_radius - 0.01
                ),
            )
            y3 = (ahead - contact) / np.linalg.norm(ahead - contact)
            x3 = np.cross(plane.n, y3)
            h = 1e-2
            v3 = (
                lift_pixel(rig=rig, plane=plane, uv=uv + h * uv_dot)
                - lift_pixel(rig=rig, plane=plane, uv=uv - h * uv_dot)
            ) / (2 * h)
            if not np.all(np.isfinite(v3)):
                v3 = np.zeros(3)
            if slip_speed != 0.0:
                across, _ = self._target(
                    context,
                    g,
                    q_obj=self._arm_point(g, a, behind=config.fingertip_radius)
                    + 0.01 * x_obj,
                )
                x3_obj = (across - contact) / np.linalg.norm(across - contact)
                v3 = v3 + slip_speed * x3_obj
            p_d = a[_ARM["pd"]] + v3 * self._period
            pushes[arm] = (contact, y3, x3, v3, p_d - contact)
        turn = self._turn_error(context, g) * config.k_turn
        arms = list(pushes)
        r_x = []
        for arm in arms:
            pusher = int(arm_state[arm][_ARM["pusher"]])
            r_x.append(plan[3 + 2 * pusher : 5 + 2 * pusher] @ x_obj)
        leads, turn_leads = pusher_leads(
            leads=[pushes[arm][4] @ pushes[arm][1] for arm in arms],
            turn_leads=[arm_state[arm][_ARM["turn_lead"]] for arm in arms],
            turn=turn,
            r_x=r_x,
            max_lead=config.max_lead,
            equal=config.equal_leads,
        )
        for arm, lead, turn_lead in zip(arms, leads, turn_leads, strict=True):
            contact, y3, x3, v3, offset = pushes[arm]
            a = arm_state[arm]
            a[_ARM["turn_lead"]] = turn_lead
            side = np.clip(
                offset @ x3, -config.max_side_lead, config.max_side_lead
            )
            a[_ARM["pd"]] = contact + lead * y3 + side * x3
            a[_ARM["vd"]] = v3
        return Phase.PUSH
