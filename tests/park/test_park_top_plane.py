"""The top plane from stereo corners, and pixels lifted onto it."""

import numpy as np

from push_servo.park.top_plane import fit_top_plane, lift_pixel, lift_velocity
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
