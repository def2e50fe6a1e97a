"""The rollout of P1's image-based pushing law, without contact dynamics.

A rectangle (the box's top face) moves on a plane by the non-holonomic
kinematics of P1 eq. (7) (integrated in Cartesian form: ``G`` moves with
speed ``v_W`` along the object-fixed direction ``y_W`` and the object turns
at ``omega_W``). The plane is imaged by a homography ``H_IW``; the
controller sees only the corners that ``observe`` gives and the target
corners, and runs the image-based law of this package: at every step
``x_bar`` (eq. 6), ``(v, omega)`` (eq. 24-25, 43-44), the pushing points'
image velocities (eq. 5) and the tools' (eq. 65-67); the tools are ideal
point pushers whose image positions are integrated.

:func:`simulate_rollout` is the loop of the kinematic job
(``kinematic.run_kinematic``, a simulated camera) and of the push
prediction (``push_prediction.predict_push``, the current image's own
homography); see ``kinematic`` for the world-speed models.
"""

import math

import numpy as np

from push_servo.pushing.allocation import allocate, perp
from push_servo.pushing.control_law import (
    PolarGains,
    pusher_levers,
    reference_point,
    saturated_control,
)
from push_servo.pushing.polar_state import (
    homography_jacobian,
    normalize,
    object_frame_in_image,
    object_homography,
    polar_state,
    polar_state_image,
)
from push_servo.pushing.pushing_points import object_to_image


def rotation_2d(yaw):
    """The 2-D rotation matrix of ``yaw`` (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def simulate_rollout(
    *,
    H_IW,
    observe,
    pose,
    goal,
    corners,
    target_corners,
    y_obj,
    pushing_obj,
    size_nom,
    to_true,
    gains: PolarGains,
    k_e: float,
    omega_lever: str,
    omega_saturation: bool,
    reference: str,
    world_speed_model: str,
    speed_scale_m_per_px: float,
    dt: float,
    duration: float,
    stop_rho_px: float,
    stop_phi_deg: float,
    pusher_offset_px: float,
    turn_efficiency: float = 1.0,
) -> list[dict]:
    """P1's closed loop from a chosen plan (see the module docstring).

    Args:
        H_IW: the homography that images the plane the box moves on.
        observe: ``observe(pose)``, the ``(4, 2)`` corners the controller
            sees of the box at ``pose`` = ``[x, y, yaw (rad)]``.
        pose, goal: the start and goal poses on that plane.
        corners, target_corners: the corners seen at the start and in the
            target image.
        y_obj, pushing_obj: the latched motion direction and the ``(2, 2)``
            pushing points ``P_L``, ``P_R`` (object coordinates; NaN: none).
        size_nom: the box's nominal top-face size (the controller's).
        to_true: true size / nominal size (the world's box).
        gains, k_e, omega_lever, omega_saturation, reference: the law, as
            in ``KinematicConfig``; so are ``world_speed_model`` and
            ``speed_scale_m_per_px`` (how the command moves the box).
        dt, duration: the step and the horizon (s).
        stop_rho_px, stop_phi_deg: the convergence test on the image state.
        pusher_offset_px: initial offset of both tools along the object's
            image x axis.
        turn_efficiency: the share of the commanded turn the box makes
            (its world turn rate is scaled by it; 1: the pushers impose
            it).

    Returns:
        One row (a dict) per step.
    """
    n_steps = int(round(duration / dt))
    has_pushers = bool(np.all(np.isfinite(pushing_obj)))
    x_obj = np.array([y_obj[1], -y_obj[0]])  # x x y = z
    y_true = normalize(v=y_obj * to_true)
    pushing_true = pushing_obj * to_true
    H_T = object_homography(corners=target_corners, size=size_nom)
    q = reference_point(pushing_obj=pushing_obj, reference=reference)
    G_star, y_star = object_frame_in_image(H_IO=H_T, y_obj=y_obj, origin=q)
    y_star_W = rotation_2d(goal[2]) @ y_true
    stop_phi = math.radians(stop_phi_deg)
    tools = None
    rows = []
    for k in range(n_steps + 1):
        H_IO = object_homography(corners=corners, size=size_nom)
        G, y_bar = object_frame_in_image(H_IO=H_IO, y_obj=y_obj, origin=q)
        x_axis = object_frame_in_image(H_IO=H_IO, y_obj=x_obj, origin=q)[1]
        x_bar = polar_state_image(G=G, G_star=G_star, y=y_bar, y_star=y_star)
        if has_pushers:
            p_img = object_to_image(H_IO=H_IO, p=pushing_obj)
            r_img = pusher_levers(G=G, y=y_bar, p_img=p_img, lever=omega_lever)
        else:
            p_img = np.full((2, 2), np.nan)
            r_img = np.full(2, math.inf)
        if tools is None:
            tools = p_img + pusher_offset_px * x_axis
        r_l, r_r = r_img if omega_saturation else (math.inf,) * 2
        cmd = saturated_control(
            x_bar=x_bar, gains=gains, r_left=r_l, r_right=r_r
        )
        R = rotation_2d(pose[2])
        y_W = R @ y_true
        x_world = polar_state(
            G=pose[:2], G_star=goal[:2], y=y_W, y_star=y_star_W
        )
        if has_pushers:
            alloc = allocate(
                v=cmd.v,
                omega=cmd.omega,
                G=G,
                y_axis=y_bar,
                x_axis=x_axis,
                p_left=p_img[0],
                p_right=p_img[1],
                tool_left=tools[0],
                tool_right=tools[1],
                k_e=k_e,
            )
            v_points = np.stack([alloc.v_point_left, alloc.v_point_right])
            v_tools = np.stack([alloc.v_tool_left, alloc.v_tool_right])
        else:
            v_points = v_tools = np.full((2, 2), np.nan)
        r_W = pushing_true @ R.T
        v_W, v_side, w_W = _world_twist(
            model=world_speed_model,
            speed_scale=speed_scale_m_per_px,
            reference=reference,
            H_IW=H_IW,
            pose=pose,
            y_W=y_W,
            r_W=r_W,
            cmd=cmd,
            v_points=v_points,
        )
        w_W *= turn_efficiency
        rW_bound = (
            np.linalg.norm(r_W[0] if w_W > 0 else r_W[1])
            if has_pushers
            else math.inf
        )
        ratio_W = 0.0 if w_W == 0 else abs(w_W) * rW_bound / max(v_W, 1e-300)
        rows.append(
            dict(
                t=k * dt,
                pose=pose.copy(),
                x_world=x_world,
                x_image=x_bar,
                v=cmd.v,
                omega=cmd.omega,
                omega_raw=cmd.omega_raw,
                v_raw=cmd.v_raw,
                saturated=cmd.saturated,
                omega_ratio=cmd.omega_ratio,
                forward_ok=cmd.forward.ok,
                v_world=v_W,
                omega_world=w_W,
                omega_ratio_world=ratio_W,
                length_unit=v_W / cmd.v if cmd.v > 0 else math.nan,
                corners=corners,
                G=G,
                pushing=p_img,
                tools=tools.copy(),
                v_tools=v_tools,
                track=np.linalg.norm(tools - p_img, axis=1),
            )
        )
        converged = x_bar[0] < stop_rho_px and abs(x_bar[2]) < stop_phi
        if converged or k == n_steps:
            break
        # Integrate: tools in the image, the object on the plane (eq. 7).
        if has_pushers:
            tools = tools + dt * v_tools
        yaw_mid = pose[2] + 0.5 * w_W * dt
        x_true = np.array([y_true[1], -y_true[0]])
        v_body = v_W * y_true + v_side * x_true
        pose = pose + dt * np.array([*(rotation_2d(yaw_mid) @ v_body), w_W])
        corners = observe(pose)
    return rows


def _world_twist(
    *, model, speed_scale, reference, H_IW, pose, y_W, r_W, cmd, v_points
):
    """``(v along y_W, v along x_W, omega)`` of the object's centre."""
    if model == "fixed":
        return speed_scale * cmd.v, 0.0, cmd.omega
    if model == "image_scale":
        J = homography_jacobian(H=H_IW, p=pose[:2])
        return cmd.v / np.linalg.norm(J @ y_W), 0.0, cmd.omega
    # "pushers": the least-squares rigid twist of the centre from both
    # points' velocities; non-holonomic (no x component) with the "centre"
    # reference, as P1 assumes. With the "pushers" reference the centre
    # moves sideways when the box turns about the pushers' midpoint.
    p_W = pose[:2] + r_W
    J = homography_jacobian(H=H_IW, p=p_W)
    w = np.linalg.solve(J, v_points[..., None])[..., 0]
    # The world frame is right-handed: z x r = (-r_y, r_x).
    x_W = np.array([y_W[1], -y_W[0]])
    cols = [np.tile(y_W, 2), perp(r=r_W, y_down=False).reshape(-1)]
    if reference != "centre":
        cols.insert(1, np.tile(x_W, 2))
    A = np.column_stack(cols)
    sol = np.linalg.lstsq(A, w.reshape(-1), rcond=None)[0]
    if reference == "centre":
        return float(sol[0]), 0.0, float(sol[1])
    return float(sol[0]), float(sol[1]), float(sol[2])
