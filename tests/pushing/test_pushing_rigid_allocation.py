"""Eq. (5) and (65) in the object's metric frame, against a real camera.

The box moves rigidly on the table, seen by a tilted pinhole camera; the
image velocity of a box-fixed point (finite differences of its projection)
must equal ``rigid_pushing_point_velocity`` fed with image-only data (the
homography of the projected corners and the image speed of the centre).
"""

import numpy as np
import pytest

from push_servo.pushing.allocation import (
    pushing_point_velocity,
    rigid_pushing_point_velocity,
    rigid_tracking_velocity,
)
from push_servo.pushing.camera_model import PinholeCamera, look_at_rotation
from push_servo.pushing.polar_state import (
    canonical_corners,
    homography_jacobian,
    object_homography,
)

SIZE = (0.40, 0.30)


def box_points(*, pose, p_obj):
    """World points (z = 0) of object-fixed points for pose (x, y, yaw)."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    p = np.atleast_2d(p_obj) @ R.T + [x, y]
    return np.column_stack([p, np.zeros(len(p))])


@pytest.fixture
def camera():
    p_WC = np.array([1.3, 0.2, 1.35])
    return PinholeCamera(
        R_WC=look_at_rotation(p_WC=p_WC, p_WT=[0.5, 0.0, 0.0]),
        p_WC=p_WC,
        focal_px=560.0,
    )


@pytest.mark.parametrize("v,omega", [(0.05, 0.0), (0.03, -0.2), (0.0, 0.3)])
def test_matches_the_projected_rigid_motion(camera, v, omega):
    pose = np.array([0.6, 0.05, np.deg2rad(100.0)])
    y_obj = np.array([0.0, -1.0])
    P_obj = np.array([0.14, 0.15])
    corners, _ = camera.project(
        p_W=box_points(pose=pose, p_obj=canonical_corners(size=SIZE))
    )
    H_IO = object_homography(corners=corners, size=SIZE)
    # The rigid motion in the world: G moves at v along y, the box turns
    # at omega about G.
    c, s = np.cos(pose[2]), np.sin(pose[2])
    y_W = np.array([c * y_obj[0] - s * y_obj[1], s * y_obj[0] + c * y_obj[1]])
    h = 1e-5

    def image_of_P(t):
        moved = pose + t * np.array([*(v * y_W), omega])
        uv, _ = camera.project(p_W=box_points(pose=moved, p_obj=P_obj))
        return uv[0]

    expected = (image_of_P(h) - image_of_P(-h)) / (2 * h)
    # Image-only inputs: the image speed of G along y (px/s).
    px_per_m = np.linalg.norm(
        homography_jacobian(H=H_IO, p=np.zeros(2)) @ y_obj
    )
    actual = rigid_pushing_point_velocity(
        v=v * px_per_m, omega=omega, H_IO=H_IO, y_obj=y_obj, p_obj=P_obj
    )
    np.testing.assert_allclose(actual, expected, atol=0.02, rtol=1e-3)
    if omega != 0.0:
        # P1's image-vector form of eq. (5) is not a rigid motion under
        # perspective: it misses by far more than the metric form.
        G_img = H_IO @ np.array([0.0, 0.0, 1.0])
        P_img = H_IO @ np.array([*P_obj, 1.0])
        y_img = homography_jacobian(H=H_IO, p=np.zeros(2)) @ y_obj
        image_form = pushing_point_velocity(
            v=v * px_per_m,
            omega=omega,
            y=y_img / np.linalg.norm(y_img),
            r=P_img[:2] / P_img[2] - G_img[:2] / G_img[2],
        )
        assert np.linalg.norm(image_form - expected) > 10 * np.linalg.norm(
            actual - expected
        )


def test_tracking_only_corrects_lateral_offsets_beyond_the_deadband(camera):
    pose = np.array([0.6, 0.05, np.deg2rad(100.0)])
    y_obj = np.array([0.0, -1.0])
    P_obj = np.array([0.14, 0.15])
    corners, _ = camera.project(
        p_W=box_points(pose=pose, p_obj=canonical_corners(size=SIZE))
    )
    H_IO = object_homography(corners=corners, size=SIZE)

    def tool_pixel(offset_obj):
        uv, _ = camera.project(
            p_W=box_points(pose=pose, p_obj=P_obj + np.asarray(offset_obj))
        )
        return uv[0]

    # A tool behind the point (along y) is not moved sideways.
    behind = rigid_tracking_velocity(
        H_IO=H_IO, y_obj=y_obj, p_obj=P_obj, p_tool=tool_pixel([0, 0.02]), k_e=2
    )
    np.testing.assert_allclose(behind, 0.0, atol=1e-9)
    # A lateral offset inside the deadband is left alone, beyond it the
    # tool is pulled back towards the point.
    inside = rigid_tracking_velocity(
        H_IO=H_IO,
        y_obj=y_obj,
        p_obj=P_obj,
        p_tool=tool_pixel([0.004, 0]),
        k_e=2,
        deadband=0.005,
    )
    np.testing.assert_allclose(inside, 0.0, atol=1e-9)
    beyond = rigid_tracking_velocity(
        H_IO=H_IO,
        y_obj=y_obj,
        p_obj=P_obj,
        p_tool=tool_pixel([0.02, 0]),
        k_e=2,
        deadband=0.005,
    )
    towards = tool_pixel([0.0, 0]) - tool_pixel([0.02, 0])
    assert beyond @ towards > 0.9 * np.linalg.norm(beyond) * np.linalg.norm(
        towards
    )


@pytest.mark.parametrize("omega", [-0.3, 0.2])
def test_pushers_reference_is_a_differential_drive(camera, omega):
    """About the pushers' midpoint M, both pushing points move only along
    y (no sliding along the face), at v -/+ omega r_x, as two wheels."""
    pose = np.array([0.6, 0.05, np.deg2rad(100.0)])
    y_obj = np.array([0.0, -1.0])
    x_obj = np.array([y_obj[1], -y_obj[0]])
    P = np.array([[0.12, 0.15], [-0.10, 0.15]])
    M = P.mean(axis=0)
    corners, _ = camera.project(
        p_W=box_points(pose=pose, p_obj=canonical_corners(size=SIZE))
    )
    H_IO = object_homography(corners=corners, size=SIZE)
    v_m = 0.04  # m/s of M along y
    px_per_m = np.linalg.norm(homography_jacobian(H=H_IO, p=M) @ y_obj)
    for p in P:
        v_img = rigid_pushing_point_velocity(
            v=v_m * px_per_m,
            omega=omega,
            H_IO=H_IO,
            y_obj=y_obj,
            p_obj=p,
            p_ref=M,
        )
        v_obj = np.linalg.solve(homography_jacobian(H=H_IO, p=p), v_img)
        r_x = (p - M) @ x_obj
        assert v_obj @ x_obj == pytest.approx(0.0, abs=1e-12)
        assert v_obj @ y_obj == pytest.approx(v_m + omega * r_x, rel=1e-9)
