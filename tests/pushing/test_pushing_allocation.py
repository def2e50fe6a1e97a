"""P1 eq. (5) and (65)-(67)."""

import math

import numpy as np

from push_servo.pushing.allocation import (
    allocate,
    pusher_velocities,
    pushing_point_velocity,
    tracking_velocity,
)
from push_servo.pushing.camera_model import PinholeCamera, look_at_rotation
from push_servo.pushing.polar_state import apply_homography


def test_eq_5_is_the_rigid_velocity_of_the_point():
    """Finite differences of a rigid point under unicycle motion."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        v, w = rng.uniform(0, 1), rng.uniform(-1, 1)
        yaw = rng.uniform(-math.pi, math.pi)
        r_obj = rng.uniform(-0.3, 0.3, 2)  # object frame (x right, y fwd)
        dt = 1e-6

        def point(t, v=v, w=w, yaw=yaw, r_obj=r_obj):
            th = yaw + w * t
            # G moves along y (body) = (-sin th, cos th) in the world.
            G = v * np.array(
                [
                    (math.cos(th) - math.cos(yaw)) / w,
                    (math.sin(th) - math.sin(yaw)) / w,
                ]
            )
            R = np.array(
                [[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]]
            )
            return G + R @ r_obj

        fd = (point(dt) - point(-dt)) / (2 * dt)
        R = np.array(
            [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
        )
        v_l, _ = pusher_velocities(v=v, omega=w, r_left=r_obj, r_right=r_obj)
        np.testing.assert_allclose(R @ v_l, fd, atol=1e-6)
        y_W = R @ [0.0, 1.0]
        vec = pushing_point_velocity(
            v=v, omega=w, y=y_W, r=R @ r_obj, y_down=False
        )
        np.testing.assert_allclose(vec, fd, atol=1e-6)


def test_eq_5_in_pixels_matches_the_image_motion():
    """Under a nadir view the pixel form (y down) is the image of eq. (5)."""
    p = np.array([0.0, 0.0, 2.0])
    cam = PinholeCamera(
        R_WC=look_at_rotation(p_WC=p, p_WT=[0, 0, 0], roll_deg=30.0),
        p_WC=p,
        focal_px=800.0,
    )
    H = cam.plane_homography()
    G_W, P_W = np.array([0.2, 0.1]), np.array([0.05, -0.1])
    y_W = np.array([math.cos(0.4), math.sin(0.4)])
    v, w = 0.3, 0.7
    vel_W = pushing_point_velocity(
        v=v, omega=w, y=y_W, r=P_W - G_W, y_down=False
    )
    eps = 1e-6
    vel_img = (
        apply_homography(H=H, p=P_W + eps * vel_W)
        - apply_homography(H=H, p=P_W - eps * vel_W)
    ) / (2 * eps)
    G_i, P_i = apply_homography(H=H, p=np.stack([G_W, P_W]))
    s = 800.0 / 2.0  # px per m
    y_i = (apply_homography(H=H, p=G_W + 1e-3 * y_W) - G_i) / 1e-3 / s
    ours = pushing_point_velocity(v=v * s, omega=w, y=y_i, r=P_i - G_i)
    np.testing.assert_allclose(ours, vel_img, rtol=1e-6)


def test_tracking_eq_65_converges_along_x_only():
    x_axis = np.array([math.cos(0.3), math.sin(0.3)])
    y_axis = np.array([-x_axis[1], x_axis[0]])
    point = np.array([100.0, 50.0])
    tool = point + 12.0 * x_axis + 5.0 * y_axis
    k_e, dt = 2.0, 0.01
    for _ in range(200):  # 2 s
        tool = tool + dt * tracking_velocity(
            p_point=point, p_tool=tool, x_axis=x_axis, k_e=k_e
        )
    e = tool - point
    assert abs(e @ x_axis) < 12.0 * math.exp(-k_e * 2.0) * 1.05
    assert abs(e @ y_axis - 5.0) < 1e-9


def test_allocate_eq_66_67():
    out = allocate(
        v=10.0,
        omega=0.2,
        G=[300, 200],
        y_axis=[0, -1],
        x_axis=[1, 0],
        p_left=[280, 240],
        p_right=[320, 240],
        tool_left=[283, 240],
        tool_right=[320, 240],
        k_e=1.0,
    )
    # Pixel frame, y down: z x r = (r_v, -r_u).
    np.testing.assert_allclose(out.v_point_left, [0.2 * 40, -10 + 0.2 * 20])
    np.testing.assert_allclose(out.v_point_right, [0.2 * 40, -10 - 0.2 * 20])
    np.testing.assert_allclose(out.v_track_left, [-3.0, 0.0])
    np.testing.assert_allclose(
        out.v_tool_left, out.v_point_left + out.v_track_left
    )
    np.testing.assert_allclose(out.v_tool_right, out.v_point_right)
