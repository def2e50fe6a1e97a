"""A fast kinematic closed loop of P1, without contact dynamics.

A rectangle (the box's top face) moves on the table plane by the
non-holonomic kinematics of P1 eq. (7) (integrated in Cartesian form: ``G``
moves with speed ``v_W`` along the object-fixed direction ``y_W`` and the
object turns at ``omega_W``; eq. 7 is the same motion in polar
coordinates). A pinhole camera (``camera_model``) at any pose sees it; the
controller sees only the four projected corners (optionally with pixel
noise) and the target corners, and runs the image-based law of this
package:

1. at the first sample, the push direction (``push_direction``, eq. 55-57
   restricted to pushable directions) and the pushing points
   (``pushing_points``, eq. 58-61) are chosen and latched in object-fixed
   coordinates;
2. at every sample, ``x_bar`` (eq. 6) from the corners, ``(v, omega)``
   (eq. 24-25) with ``v >= 0`` and ``|omega| <= v / r`` (eq. 43-44);
3. the pushing points' image velocities (eq. 5) and the tools' desired
   image velocities (eq. 65-67); the tools are ideal point pushers whose
   image positions are integrated.

How the image command moves the world object (``world_speed_model``):

- ``"pushers"`` (default): the pushing points move in the image at their
  eq. (5) velocities; their world velocities follow from the true
  Jacobian of the table-to-image homography at each point, and the
  object's ``(v_W, omega_W)`` is the least-squares non-holonomic twist
  consistent with both (ideal pushers that impose the motion, as P1
  assumes). Needs pushing points.
- ``"image_scale"``: ``v_W = v / ||J(G) y_W||`` (the world speed whose image
  at ``G`` is ``v`` px/s along ``y_bar``), ``omega_W = omega``.
- ``"fixed"``: ``v_W = c v`` with ``c = speed_scale_m_per_px`` and
  ``omega_W = omega``: the closed loop of P1 eq. (27), where the commanded
  image speed is applied as world speed in the unit ``c`` (P1 sec. 3.5
  uses 1 mm per px).

The simulation uses ground truth (pose, camera) only to move and to
project the object and to score; the controller path uses pixels and the
box's nominal size (object knowledge).
"""

import dataclasses
import math

import numpy as np

from push_servo.pushing.camera_model import (
    PinholeCamera,
    focal_length_px,
    look_at_rotation,
    rotation_from_rpy_deg,
)
from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.polar_state import apply_homography, canonical_corners
from push_servo.pushing.push_direction import (
    PushDirection,
    choose_push_direction,
)
from push_servo.pushing.pushing_points import box_pushing_points
from push_servo.pushing.rollout import rotation_2d, simulate_rollout


def _list(*values):
    return dataclasses.field(default_factory=lambda: list(values))


@dataclasses.dataclass
class CameraConfig:
    """Pose and intrinsics of the simulated camera (ground truth).

    The pose is ``position_m`` and either ``look_at_m`` (a point on the
    optical axis; ``x_C`` horizontal, then ``roll_deg`` about the axis) or,
    if ``look_at_m`` is empty, ``rpy_deg`` (Drake roll-pitch-yaw of
    ``R_WC``, camera frame z forward, x right, y down; nadir is (180, 0,
    0)). Intrinsics: ``focal_px`` if > 0, else ``focal_mm / pixel_size_mm``.
    """

    position_m: list[float] = _list(0.55, -0.75, 1.25)
    look_at_m: list[float] = _list(0.55, 0.05, 0.0)
    roll_deg: float = 0.0
    rpy_deg: list[float] = _list(180.0, 0.0, 0.0)
    focal_mm: float = 3.3
    pixel_size_mm: float = 0.006
    focal_px: float = 0.0
    width: int = 640
    height: int = 480


@dataclasses.dataclass
class KinematicConfig:
    """One kinematic scenario; see ``diagrams/kinematic.yaml``.

    Poses are ``[x (m), y (m), yaw (deg)]`` of the box frame on the table.
    """

    gains: PolarGains = dataclasses.field(
        default_factory=lambda: PolarGains(k_rho=0.2, k_alpha=1.4, k_phi=0.6)
    )
    k_e: float = 2.0
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    box_size_m: list[float] = _list(0.40, 0.30)
    nominal_box_size_m: list[float] = _list(0.40, 0.30)
    start_pose: list[float] = _list(0.40, 0.30, 35.0)
    goal_pose: list[float] = _list(0.60, 0.0, 0.0)
    mu: float = 0.5
    restrict_to_box_faces: bool = True
    delta_gamma_deg: float = 10.0
    # Bound on the pushing points' lever arm (m, box_pushing_points); 0: none.
    max_pusher_lever_m: float = 0.0
    direction: str = "optimal"
    """``optimal`` (least eq. 55 cost), ``random`` (a random feasible
    candidate, seeded) or ``fixed`` (``fixed_direction_deg``)."""
    fixed_direction_deg: float = 90.0
    direction_samples: int = 720
    omega_saturation: bool = True
    omega_lever: str = "norm"
    # The unicycle's reference point (control_law.reference_point).
    reference: str = "centre"
    world_speed_model: str = "pushers"
    speed_scale_m_per_px: float = 0.001
    dt: float = 0.04
    duration: float = 90.0
    stop_rho_px: float = 0.005
    stop_phi_deg: float = 0.01
    pixel_noise_px: float = 0.0
    pusher_offset_px: float = 0.0
    """Initial offset of both tools along the object's image x axis."""
    seed: int = 0


@dataclasses.dataclass
class KinematicResult:
    """Time series (one row per control sample) and summary of a run."""

    config: KinematicConfig
    feasible: bool
    reason: str
    direction: PushDirection
    pushing_obj: np.ndarray
    """``(2, 2)`` latched ``P_L``, ``P_R`` in object coordinates."""
    camera: PinholeCamera
    target_corners: np.ndarray
    t: np.ndarray
    pose_W: np.ndarray
    """``(n, 3)`` box pose ``[x, y, yaw (rad)]``."""
    x_world: np.ndarray
    """``(n, 3)`` world state ``[rho (m), alpha, phi]`` for ``y_obj``."""
    x_image: np.ndarray
    """``(n, 3)`` measured state ``[rho_bar (px), alpha_bar, phi_bar]``."""
    v: np.ndarray
    omega: np.ndarray
    omega_raw: np.ndarray
    v_raw: np.ndarray
    saturated: np.ndarray
    omega_ratio: np.ndarray
    """``|omega| r / v`` of the image command (eq. 43 holds if <= 1)."""
    forward_ok: np.ndarray
    """Eq. (42) on the measured state."""
    v_world: np.ndarray
    omega_world: np.ndarray
    omega_ratio_world: np.ndarray
    """``|omega_W| r_W / v_W`` with world pushing-point distances."""
    length_unit_m: np.ndarray
    """``v_W / v`` (m/px), the unit ``c`` of ``stability.measure_t_bounds``."""
    corners_image: np.ndarray
    G_image: np.ndarray
    pushing_image: np.ndarray
    """``(n, 2, 2)`` pushing points ``P_L``, ``P_R`` in the image."""
    tools_image: np.ndarray
    """``(n, 2, 2)`` integrated tool positions (left, right)."""
    v_tools: np.ndarray
    """``(n, 2, 2)`` eq. (66)-(67) tool velocities (px/s)."""
    tracking_error: np.ndarray
    """``(n, 2)`` distance tool - pushing point (px), left and right."""
    summary: dict


def make_camera(*, config: CameraConfig) -> PinholeCamera:
    """The ``PinholeCamera`` of a ``CameraConfig``."""
    p_WC = np.asarray(config.position_m, dtype=float)
    if len(config.look_at_m) == 3:
        R_WC = look_at_rotation(
            p_WC=p_WC, p_WT=config.look_at_m, roll_deg=config.roll_deg
        )
    else:
        R_WC = rotation_from_rpy_deg(rpy_deg=config.rpy_deg)
    f = focal_length_px(
        focal_mm=config.focal_mm,
        pixel_size_mm=config.pixel_size_mm,
        focal_px=config.focal_px,
    )
    return PinholeCamera(
        R_WC=R_WC,
        p_WC=p_WC,
        focal_px=f,
        width=int(config.width),
        height=int(config.height),
    )


def _pose(values):
    x, y, yaw_deg = (float(v) for v in values)
    return np.array([x, y, math.radians(yaw_deg)])


def box_corners_world(*, pose, size):
    """``(4, 2)`` world corners of the box top face at ``[x, y, yaw]``."""
    return canonical_corners(size=size) @ rotation_2d(pose[2]).T + pose[:2]


def _direction(config, corners, target_corners, rng):
    mu = config.mu if config.restrict_to_box_faces else None
    choice = choose_push_direction(
        corners=corners,
        target_corners=target_corners,
        gains=config.gains,
        size=config.nominal_box_size_m,
        mu=mu,
        delta_gamma=math.radians(config.delta_gamma_deg),
        max_lever=config.max_pusher_lever_m or None,
        n_samples=config.direction_samples,
    )
    if config.direction == "optimal" or not choice.feasible:
        return choice
    if config.direction == "random":
        idx = np.flatnonzero(choice.feasible_mask)
        theta = float(choice.thetas[rng.choice(idx)])
    elif config.direction == "fixed":
        theta = math.radians(config.fixed_direction_deg)
    else:
        raise ValueError(f"unknown direction rule {config.direction!r}")
    y_obj = np.array([math.cos(theta), math.sin(theta)])
    pts = None
    if mu is not None:
        pts = box_pushing_points(
            size=config.nominal_box_size_m,
            y_obj=y_obj,
            mu=mu,
            delta_gamma=math.radians(config.delta_gamma_deg),
            max_lever=config.max_pusher_lever_m or None,
        )
    choice.theta = theta
    choice.y_obj = y_obj
    choice.pushing = pts
    if pts is not None and not (
        pts.feasible and pts.face_left == pts.face_right
    ):
        choice.feasible = False
        choice.reason = f"the fixed direction is not pushable: {pts.reason}"
    return choice


def run_kinematic(*, config: KinematicConfig) -> KinematicResult:
    """Runs the kinematic closed loop; see the module docstring."""
    rng = np.random.default_rng(config.seed)
    camera = make_camera(config=config.camera)
    H_IW = camera.plane_homography()
    size_true = np.asarray(config.box_size_m, dtype=float)
    size_nom = np.asarray(config.nominal_box_size_m, dtype=float)
    to_true = size_true / size_nom
    goal = _pose(config.goal_pose)
    pose = _pose(config.start_pose)
    noise = config.pixel_noise_px

    def observe(p):
        uv = apply_homography(
            H=H_IW, p=box_corners_world(pose=p, size=size_true)
        )
        if noise > 0.0:
            uv = uv + rng.normal(scale=noise, size=uv.shape)
        return uv

    target_corners = observe(goal)
    corners = observe(pose)
    choice = _direction(config, corners, target_corners, rng)
    if choice.pushing is not None and choice.pushing.feasible:
        pushing_obj = np.stack([choice.pushing.p_left, choice.pushing.p_right])
    else:
        pushing_obj = np.full((2, 2), np.nan)
    has_pushers = bool(np.all(np.isfinite(pushing_obj)))
    if config.world_speed_model not in ("pushers", "image_scale", "fixed"):
        raise ValueError(
            f"unknown world_speed_model {config.world_speed_model!r}"
        )
    rows = []
    feasible = choice.feasible and (
        has_pushers or config.world_speed_model != "pushers"
    )
    reason = choice.reason
    if choice.feasible and not feasible:
        reason = "the 'pushers' world-speed model needs pushing points"
    if feasible:
        rows = simulate_rollout(
            H_IW=H_IW,
            observe=observe,
            pose=pose,
            goal=goal,
            corners=corners,
            target_corners=target_corners,
            y_obj=choice.y_obj,
            pushing_obj=pushing_obj,
            size_nom=config.nominal_box_size_m,
            to_true=to_true,
            gains=config.gains,
            k_e=config.k_e,
            omega_lever=config.omega_lever,
            omega_saturation=config.omega_saturation,
            reference=config.reference,
            world_speed_model=config.world_speed_model,
            speed_scale_m_per_px=config.speed_scale_m_per_px,
            dt=config.dt,
            duration=config.duration,
            stop_rho_px=config.stop_rho_px,
            stop_phi_deg=config.stop_phi_deg,
            pusher_offset_px=config.pusher_offset_px,
        )
    return _result(
        config=config,
        feasible=feasible,
        reason=reason,
        choice=choice,
        pushing_obj=pushing_obj,
        camera=camera,
        target_corners=target_corners,
        rows=rows,
    )


def _stack(rows, key, shape):
    if not rows:
        return np.zeros((0, *shape))
    return np.array([r[key] for r in rows], dtype=float).reshape(-1, *shape)


def _result(
    *,
    config,
    feasible,
    reason,
    choice,
    pushing_obj,
    camera,
    target_corners,
    rows,
):
    get = lambda key, shape=(): _stack(rows, key, shape)  # noqa: E731
    res = KinematicResult(
        config=config,
        feasible=feasible,
        reason=reason,
        direction=choice,
        pushing_obj=pushing_obj,
        camera=camera,
        target_corners=target_corners,
        t=get("t"),
        pose_W=get("pose", (3,)),
        x_world=get("x_world", (3,)),
        x_image=get("x_image", (3,)),
        v=get("v"),
        omega=get("omega"),
        omega_raw=get("omega_raw"),
        v_raw=get("v_raw"),
        saturated=get("saturated").astype(bool),
        omega_ratio=get("omega_ratio"),
        forward_ok=get("forward_ok").astype(bool),
        v_world=get("v_world"),
        omega_world=get("omega_world"),
        omega_ratio_world=get("omega_ratio_world"),
        length_unit_m=get("length_unit"),
        corners_image=get("corners", (4, 2)),
        G_image=get("G", (2,)),
        pushing_image=get("pushing", (2, 2)),
        tools_image=get("tools", (2, 2)),
        v_tools=get("v_tools", (2, 2)),
        tracking_error=get("track", (2,)),
        summary={},
    )
    res.summary = _summary(res)
    return res


def _finite_max(values):
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(values.max()) if values.size else math.nan


def _summary(res: KinematicResult) -> dict:
    cfg = res.config
    s = {
        "feasible": bool(res.feasible),
        "reason": res.reason,
        "direction_rule": cfg.direction,
        "direction_theta_deg": math.degrees(res.direction.theta)
        if res.feasible
        else math.nan,
    }
    if not res.feasible or res.t.size == 0:
        return s
    last_x = res.x_image[-1]
    d = np.diff(res.pose_W[:, :2], axis=0)
    s.update(
        steps=int(res.t.size - 1),
        final_time_s=float(res.t[-1]),
        converged=bool(
            last_x[0] < cfg.stop_rho_px
            and abs(last_x[2]) < math.radians(cfg.stop_phi_deg)
        ),
        initial_rho_m=float(res.x_world[0, 0]),
        initial_rho_px=float(res.x_image[0, 0]),
        initial_alpha_bar_deg=math.degrees(res.x_image[0, 1]),
        initial_phi_bar_deg=math.degrees(res.x_image[0, 2]),
        final_rho_m=float(res.x_world[-1, 0]),
        final_phi_deg=abs(math.degrees(res.x_world[-1, 2])),
        final_rho_px=float(last_x[0]),
        final_phi_bar_deg=abs(math.degrees(last_x[2])),
        min_v=float(res.v.min()),
        min_v_raw=float(res.v_raw.min()),
        max_omega_ratio=_finite_max(res.omega_ratio),
        max_omega_ratio_world=_finite_max(res.omega_ratio_world),
        saturated_fraction=float(res.saturated.mean()),
        forward_conditions_held=bool(res.forward_ok.all()),
        path_length_m=float(np.linalg.norm(d, axis=1).sum()),
        max_tracking_error_px=_finite_max(res.tracking_error),
    )
    return s


def kinematic_report(result: KinematicResult) -> dict:
    """A JSON-able report: the summary, the direction and the config."""
    cfg = dataclasses.asdict(result.config)

    def clean(value):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v) for v in value]
        if isinstance(value, np.generic):
            return clean(value.item())
        return value

    pushing = result.pushing_obj
    return clean(
        {
            "summary": dict(result.summary),
            "direction": {
                "y_obj": [float(v) for v in result.direction.y_obj],
                "pushing_points_obj_m": pushing.tolist(),
                "initial_x_bar": [float(v) for v in result.direction.x_bar],
            },
            "config": cfg,
        }
    )
