"""P1 eq. (6) on images, and Proposition 1 (signs of alpha and phi)."""

import math

import cv2
import numpy as np
import pytest

from push_servo.pushing.camera_model import PinholeCamera, look_at_rotation
from push_servo.pushing.polar_state import (
    apply_homography,
    canonical_corners,
    homography_from_points,
    map_direction_with_homography,
    object_frame_in_image,
    object_homography,
    polar_state,
    polar_state_from_corners,
)

SIZE = (0.40, 0.30)


def _rot(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s], [s, c]])


def _camera(rng, *, height, tilt_deg, look, focal_px):
    az = rng.uniform(0.0, 2.0 * math.pi)
    d = height * math.tan(math.radians(tilt_deg))
    p = np.array(
        [look[0] - d * math.cos(az), look[1] - d * math.sin(az), height]
    )
    R = look_at_rotation(
        p_WC=p, p_WT=[look[0], look[1], 0.0], roll_deg=rng.uniform(-180, 180)
    )
    return PinholeCamera(R_WC=R, p_WC=p, focal_px=focal_px)


def _sample(rng, cam, look, spread):
    """World and image states for one random (pose, target, y_obj)."""
    G = look + rng.uniform(-spread, spread, 2)
    Gs = look + rng.uniform(-spread, spread, 2)
    yaw, yaws, th = rng.uniform(-math.pi, math.pi, 3)
    y_obj = np.array([math.cos(th), math.sin(th)])
    c_W = canonical_corners(size=SIZE) @ _rot(yaw).T + G
    cs_W = canonical_corners(size=SIZE) @ _rot(yaws).T + Gs
    depth = cam.project(p_W=np.c_[np.r_[c_W, cs_W], np.zeros(8)])[1]
    if (depth <= 0.05).any():
        return None
    H = cam.plane_homography()
    # Object coordinates are metric (canonical size = true size), so the
    # world direction of y_obj is y_obj rotated by the yaw.
    x_w = polar_state(
        G=G, G_star=Gs, y=_rot(yaw) @ y_obj, y_star=_rot(yaws) @ y_obj
    )
    x_i = polar_state_from_corners(
        corners=apply_homography(H=H, p=c_W),
        target_corners=apply_homography(H=H, p=cs_W),
        y_obj=y_obj,
        size=SIZE,
    )
    return x_w, x_i


def test_affine_view_equals_world_state():
    """A camera looking straight down is a similarity: T = diag(f/h, 1, 1)."""
    rng = np.random.default_rng(0)
    count = 0
    for _ in range(300):
        h = rng.uniform(1.0, 5.0)
        f = rng.uniform(300.0, 2000.0)
        look = rng.uniform(-1.0, 1.0, 2)
        cam = _camera(rng, height=h, tilt_deg=0.0, look=look, focal_px=f)
        out = _sample(rng, cam, look, 0.8)
        if out is None:
            continue
        x_w, x_i = out
        count += 1
        assert x_i[0] == pytest.approx(f / h * x_w[0], rel=1e-9)
        # Angles agree in value (and sign), modulo the +-pi seam.
        for j in (1, 2):
            d = (x_i[j] - x_w[j] + math.pi) % (2 * math.pi) - math.pi
            assert abs(d) < 1e-9
    assert count > 250


def test_signs_kept_under_strong_perspective():
    """Proposition 1: sign(alpha_bar) = sign(alpha) always; phi keeps its
    sign away from 0 and pi (near 0 the T_0 rho term of eq. 21 may flip
    it, which is the singular case P1 handles with T_0)."""
    rng = np.random.default_rng(1)
    n = flips_near_zero = 0
    for _ in range(1500):
        look = rng.uniform(-0.3, 0.3, 2)
        cam = _camera(
            rng,
            height=rng.uniform(0.8, 3.0),
            tilt_deg=rng.uniform(0.0, 60.0),
            look=look,
            focal_px=rng.uniform(300.0, 2000.0),
        )
        out = _sample(rng, cam, look, 0.6)
        if out is None:
            continue
        x_w, x_i = out
        n += 1
        if 1e-6 < abs(x_w[1]) < math.pi - 1e-3:
            assert np.sign(x_i[1]) == np.sign(x_w[1])
        if math.radians(30) <= abs(x_w[2]) <= math.radians(150):
            assert np.sign(x_i[2]) == np.sign(x_w[2])
        elif np.sign(x_i[2]) != np.sign(x_w[2]):
            flips_near_zero += 1
    assert n > 1200
    assert flips_near_zero > 0  # the perspective effect is really there


def test_without_the_y_flip_signs_reverse():
    """The v-down pixel frame is mirrored: eq. (6) on raw pixels negates."""
    rng = np.random.default_rng(2)
    look = np.zeros(2)
    cam = _camera(rng, height=2.0, tilt_deg=30.0, look=look, focal_px=800.0)
    H = cam.plane_homography()
    c_W = canonical_corners(size=SIZE) @ _rot(0.3).T + [0.3, -0.2]
    cs_W = canonical_corners(size=SIZE)
    args = dict(
        corners=apply_homography(H=H, p=c_W),
        target_corners=apply_homography(H=H, p=cs_W),
        y_obj=[0.0, 1.0],
        size=SIZE,
    )
    x_down = polar_state_from_corners(**args)
    x_raw = polar_state_from_corners(**args, y_down=False)
    np.testing.assert_allclose(x_raw[1:], -x_down[1:], atol=1e-12)
    assert x_down[2] > 0  # the box is turned +0.3 rad (CCW from above)


def test_map_direction_with_homography_matches_corners():
    """G*, y* through H (current -> target image) equal the direct path."""
    rng = np.random.default_rng(3)
    cam = _camera(rng, height=1.5, tilt_deg=45.0, look=[0, 0], focal_px=700.0)
    H_IW = cam.plane_homography()
    corners = apply_homography(
        H=H_IW, p=canonical_corners(size=SIZE) @ _rot(-0.7).T + [-0.4, 0.3]
    )
    target = apply_homography(H=H_IW, p=canonical_corners(size=SIZE))
    H, _ = cv2.findHomography(corners, target)
    y_obj = np.array([0.6, 0.8])
    G, y = object_frame_in_image(
        H_IO=object_homography(corners=corners, size=SIZE), y_obj=y_obj
    )
    for step in (1.0, 25.0):
        G_star, y_star = map_direction_with_homography(H=H, G=G, y=y, step=step)
        G_ref, y_ref = object_frame_in_image(
            H_IO=object_homography(corners=target, size=SIZE), y_obj=y_obj
        )
        np.testing.assert_allclose(G_star, G_ref, atol=1e-6)
        np.testing.assert_allclose(y_star, y_ref, atol=1e-7)


def test_homography_matches_opencv_and_centre_is_exact():
    rng = np.random.default_rng(4)
    src = canonical_corners(size=SIZE)
    cam = _camera(rng, height=1.0, tilt_deg=55.0, look=[0, 0], focal_px=600.0)
    H_IW = cam.plane_homography()
    dst = apply_homography(H=H_IW, p=src @ _rot(0.4).T + [0.1, 0.2])
    H = homography_from_points(src=src, dst=dst)
    H_cv, _ = cv2.findHomography(src, dst)
    grid = rng.uniform(-0.5, 0.5, (50, 2))
    np.testing.assert_allclose(
        apply_homography(H=H, p=grid),
        apply_homography(H=H_cv, p=grid),
        atol=1e-3,  # OpenCV's own solution is good to ~1e-5 px here
    )
    np.testing.assert_allclose(apply_homography(H=H, p=src), dst, atol=1e-9)
    # The image mass centre is the projection of the true centre, which
    # under perspective differs from the mean of the image corners.
    corners = apply_homography(H=H_IW, p=canonical_corners(size=SIZE))
    G, _ = object_frame_in_image(
        H_IO=object_homography(corners=corners, size=SIZE), y_obj=[0, 1]
    )
    G_true = apply_homography(H=H_IW, p=np.zeros(2))
    np.testing.assert_allclose(G, G_true, atol=1e-9)
    assert np.linalg.norm(corners.mean(axis=0) - G_true) > 0.5
