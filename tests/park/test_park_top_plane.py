"""The top plane from stereo corners, and pixels lifted onto it."""

import numpy as np
import pytest

from push_servo.park.top_plane import (
    fit_top_plane,
    lift_pixel,
    lift_velocity,
    point_above,
)
from push_servo.stereo.rig import StereoRig, intrinsics_matrix, project_points


def rig():
    K = intrinsics_matrix(
        focal_x=560, focal_y=560, center_x=319.5, center_y=239.5
    )
    return StereoRig.side_by_side(K_l=K, K_r=K, baseline=0.15)


def tilted_square(*, centre, normal, half=0.2):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    return np.array(
        [
            centre + half * (sa * a + sb * b)
            for sa, sb in [(1, 1), (-1, 1), (-1, -1), (1, -1)]
        ]
    ), normal


def test_plane_and_lifted_points_are_exact_with_the_true_rig():
    dut_rig = rig()
    corners, normal = tilted_square(
        centre=np.array([0.05, 0.1, 1.4]), normal=[0.1, -0.6, -0.8]
    )
    uv_l, uv_r = project_points(rig=dut_rig, p_ClQ=corners)
    plane, p_Cl = fit_top_plane(
        rig=dut_rig, corners_left=uv_l, corners_right=uv_r
    )
    np.testing.assert_allclose(p_Cl, corners, atol=1e-9)
    assert plane.n @ corners.mean(axis=0) < 0  # Normal towards the camera.
    # Any pixel of the face lifts back onto the face.
    q = 0.3 * corners[0] + 0.5 * corners[1] + 0.2 * corners[2]
    (uv,), _ = project_points(rig=dut_rig, p_ClQ=q[None, :])
    np.testing.assert_allclose(lift_pixel(rig=dut_rig, plane=plane, uv=uv), q)
    above = lift_pixel(rig=dut_rig, plane=plane, uv=uv, height=0.1)
    assert abs((above - q) @ plane.n) > 0.09


def test_lifted_velocity_matches_finite_differences():
    dut_rig = rig()
    corners, _ = tilted_square(
        centre=np.array([0.0, 0.0, 1.5]), normal=[0, -0.5, -1]
    )
    uv_l, uv_r = project_points(rig=dut_rig, p_ClQ=corners)
    plane, _ = fit_top_plane(rig=dut_rig, corners_left=uv_l, corners_right=uv_r)
    uv, uv_dot, dt = np.array([300.0, 250.0]), np.array([12.0, -5.0]), 1e-4
    expected = (
        lift_pixel(rig=dut_rig, plane=plane, uv=uv + dt * uv_dot)
        - lift_pixel(rig=dut_rig, plane=plane, uv=uv)
    ) / dt
    np.testing.assert_allclose(
        lift_velocity(rig=dut_rig, plane=plane, uv=uv, uv_dot=uv_dot),
        expected,
        rtol=1e-3,
    )


def test_a_zoom_divides_the_nominal_depth():
    """What PushSupervisor._follow_zoom assumes: pixels zoomed by k about
    the principal point, triangulated with the unchanged nominal model, give
    the same x, y and the depth over k; the plane fitted to zoomed corners
    is the old plane mapped by diag(1, 1, 1/k)."""
    from push_servo.stereo.triangulation import triangulate_points

    nominal = rig()
    k = 1.15
    centre = np.array([319.5, 239.5])
    corners, _ = tilted_square(
        centre=np.array([0.05, 0.1, 1.4]), normal=[0.1, -0.6, -1.0]
    )
    uv_l, uv_r = project_points(rig=nominal, p_ClQ=corners)
    zoom_l, zoom_r = centre + k * (uv_l - centre), centre + k * (uv_r - centre)
    before = triangulate_points(rig=nominal, uv_l=uv_l, uv_r=uv_r)
    after = triangulate_points(rig=nominal, uv_l=zoom_l, uv_r=zoom_r)
    np.testing.assert_allclose(after, before * [1.0, 1.0, 1.0 / k], atol=1e-9)
    old, _ = fit_top_plane(rig=nominal, corners_left=uv_l, corners_right=uv_r)
    new, _ = fit_top_plane(
        rig=nominal, corners_left=zoom_l, corners_right=zoom_r
    )
    n = old.n / np.array([1.0, 1.0, 1.0 / k])
    np.testing.assert_allclose(new.n, n / np.linalg.norm(n), atol=1e-9)
    assert new.d == pytest.approx(old.d / np.linalg.norm(n), abs=1e-9)


def test_point_above_is_straight_above_not_along_the_ray():
    """A waypoint ``height`` above a face point lies on the face's normal
    through it; the point at that height on the viewing ray does not (it
    is ``height`` times the slant's tangent towards the camera)."""
    dut_rig = rig()
    normal = np.array([0.0, -0.7, -0.7])  # Seen at a 45 deg slant.
    corners, normal = tilted_square(
        centre=np.array([0.0, 0.0, 1.5]), normal=normal
    )
    uv_l, uv_r = project_points(rig=dut_rig, p_ClQ=corners)
    plane, _ = fit_top_plane(rig=dut_rig, corners_left=uv_l, corners_right=uv_r)
    q = corners.mean(axis=0)
    (uv,), _ = project_points(rig=dut_rig, p_ClQ=q[None, :])
    height = 0.1
    dut = point_above(rig=dut_rig, plane=plane, uv=uv, height=height)
    np.testing.assert_allclose(dut, q + height * plane.n, atol=1e-9)
    on_ray = lift_pixel(rig=dut_rig, plane=plane, uv=uv, height=height)
    sideways = (on_ray - q) - ((on_ray - q) @ plane.n) * plane.n
    # The ray's point is off by ~height * tan(slant) (the slant here is
    # the angle between the ray to q and the normal).
    ray = q / np.linalg.norm(q)
    slant = np.arccos(abs(ray @ plane.n))
    assert np.linalg.norm(sideways) == pytest.approx(
        height * np.tan(slant), rel=1e-6
    )
