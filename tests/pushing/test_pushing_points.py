"""P1 sec. 5, eq. (58)-(61): pushing points on convex contours and boxes."""

import math

import numpy as np
import pytest

from push_servo.pushing.camera_model import PinholeCamera, look_at_rotation
from push_servo.pushing.polar_state import (
    apply_homography,
    canonical_corners,
    cross_z,
    object_homography,
)
from push_servo.pushing.pushing_points import (
    box_pushing_points,
    ellipse_contour,
    image_to_object,
    object_to_image,
    polygon_centroid,
    select_pushing_points,
    superellipse_contour,
)

MU = 0.5
BETA_MAX = math.atan(MU)


def _egg(n=720):
    """A smooth convex egg: two half-ellipses of different x semi-axes."""
    p = ellipse_contour(a=1.0, b=0.22, n=n)
    p[:, 0] *= np.where(p[:, 0] > 0, 0.34, 0.24)
    return p


SHAPES = {
    "ellipse": ellipse_contour(a=0.30, b=0.20),
    "superellipse": superellipse_contour(a=0.30, b=0.20, exponent=4.0),
    "egg": _egg(),
}


def _on_contour(p, points):
    a = points
    b = np.roll(points, -1, axis=0)
    ab = b - a
    s = np.clip(((p - a) * ab).sum(1) / (ab * ab).sum(1), 0, 1)
    return np.linalg.norm(a + s[:, None] * ab - p, axis=1).min()


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_smooth_contours(name):
    points = SHAPES[name]
    G = polygon_centroid(points=points)
    feasible = 0
    for th in np.radians(np.arange(0, 360, 15)):
        y = np.array([math.cos(th), math.sin(th)])
        res = select_pushing_points(points=points, G=G, y=y, mu=MU)
        if not res.feasible:
            assert res.reason
            continue
        feasible += 1
        assert abs(res.beta_left) < BETA_MAX
        assert abs(res.beta_right) < BETA_MAX
        assert cross_z(a=y, b=res.p_left - G) > 0  # left of the axis
        assert cross_z(a=y, b=res.p_right - G) < 0
        assert _on_contour(res.p_left, points) < 1e-9
        assert _on_contour(res.p_right, points) < 1e-9
        assert res.gamma_min < res.gamma_left < math.pi < res.gamma_right
        assert res.gamma_right < res.gamma_max
    assert feasible >= 12


def test_region_matches_the_analytic_ellipse():
    """gamma_min/max agree with eq. (58)-(59) on the exact ellipse."""
    a, b = 0.30, 0.20
    points = ellipse_contour(a=a, b=b, n=4000)
    t = np.linspace(0, 2 * math.pi, 200001)
    B = np.stack([a * np.cos(t), b * np.sin(t)], 1)
    n_in = -np.stack([np.cos(t) / a, np.sin(t) / b], 1)
    for th in np.radians([90.0, 100.0, 120.0]):
        y = np.array([math.cos(th), math.sin(th)])
        res = select_pushing_points(
            points=points, G=[0, 0], y=y, mu=MU, delta_gamma=math.radians(10)
        )
        assert res.feasible
        beta = np.arctan2(cross_z(a=y, b=n_in), n_in @ y)
        gam = np.mod(np.arctan2(cross_z(a=y, b=B), B @ y), 2 * math.pi)
        inside = np.abs(beta) < BETA_MAX
        order = np.argsort(gam)
        g_sorted, in_sorted = gam[order], inside[order]
        k = np.searchsorted(g_sorted, math.pi)
        lo = k
        while in_sorted[lo - 1]:
            lo -= 1
        hi = k
        while in_sorted[hi + 1]:
            hi += 1
        assert res.gamma_min == pytest.approx(g_sorted[lo], abs=2e-3)
        assert res.gamma_max == pytest.approx(g_sorted[hi], abs=2e-3)


def test_box_points_on_one_face():
    size = (0.40, 0.30)
    res = box_pushing_points(
        size=size, y_obj=[0, 1], mu=MU, delta_gamma=math.radians(10)
    )
    assert res.feasible and res.face_left == res.face_right == 2
    x = 0.15 * math.tan(math.atan(0.2 / 0.15) - math.radians(10))
    np.testing.assert_allclose(res.p_left, [-x, -0.15], atol=1e-12)
    np.testing.assert_allclose(res.p_right, [x, -0.15], atol=1e-12)
    for deg in (-20, 0, 20, 75, 90, 110, 180, 200, 265, 290):
        th = math.radians(deg)
        y = [math.cos(th), math.sin(th)]
        res = box_pushing_points(size=size, y_obj=y, mu=MU)
        assert res.feasible, (deg, res.reason)
        assert res.face_left == res.face_right
        assert abs(res.beta_left) < BETA_MAX
        assert res.beta_left == pytest.approx(res.beta_right)  # flat face
        assert cross_z(a=y, b=res.p_left) > 0 > cross_z(a=y, b=res.p_right)


def test_infeasible_directions_are_reported():
    size = (0.40, 0.30)
    res = box_pushing_points(size=size, y_obj=[1, 1], mu=MU)
    assert not res.feasible and "friction cone" in res.reason
    assert np.isnan(res.p_left).all()
    res = box_pushing_points(
        size=size, y_obj=[0, 1], mu=MU, delta_gamma=math.radians(60)
    )
    assert not res.feasible and "margin" in res.reason
    res = select_pushing_points(
        points=SHAPES["ellipse"], G=[0, 0], y=[1, 1], mu=0.01
    )
    assert not res.feasible


def test_points_latched_in_object_coordinates_follow_the_object():
    size = (0.40, 0.30)
    p = np.array([0.3, -1.2, 1.4])
    cam = PinholeCamera(
        R_WC=look_at_rotation(p_WC=p, p_WT=[0, 0, 0]), p_WC=p, focal_px=700.0
    )
    H_IW = cam.plane_homography()

    def corners(x, y, yaw):
        c, s = math.cos(yaw), math.sin(yaw)
        R = np.array([[c, -s], [s, c]])
        return canonical_corners(size=size) @ R.T + [x, y], R

    pts = box_pushing_points(size=size, y_obj=[0, 1], mu=MU)
    c0, _ = corners(0.1, 0.2, 0.3)
    H0 = object_homography(corners=apply_homography(H=H_IW, p=c0), size=size)
    img0 = object_to_image(H_IO=H0, p=pts.p_left)
    np.testing.assert_allclose(
        image_to_object(H_IO=H0, p=img0), pts.p_left, atol=1e-12
    )
    # After a motion, the latched point maps onto the same material point.
    c1, R1 = corners(-0.2, 0.4, 1.1)
    H1 = object_homography(corners=apply_homography(H=H_IW, p=c1), size=size)
    truth = apply_homography(H=H_IW, p=R1 @ pts.p_left + [-0.2, 0.4])
    np.testing.assert_allclose(
        object_to_image(H_IO=H1, p=pts.p_left), truth, atol=1e-8
    )


@pytest.mark.parametrize("max_lever", [0.05, 0.09, 0.12])
@pytest.mark.parametrize("theta_deg", [-90.0, -80.0, 0.0, 95.0])
def test_lever_limit_keeps_points_on_their_face(theta_deg, max_lever):
    size = (0.40, 0.30)
    y = np.array([math.cos(math.radians(theta_deg)), 0.0])
    y[1] = math.sin(math.radians(theta_deg))
    free = box_pushing_points(size=size, y_obj=y, mu=0.3)
    dut = box_pushing_points(size=size, y_obj=y, mu=0.3, max_lever=max_lever)
    x = np.array([y[1], -y[0]])
    for name, sign in (("p_left", -1.0), ("p_right", 1.0)):
        p_free, p = getattr(free, name), getattr(dut, name)
        lever = p @ x
        assert sign * lever > 0.0
        assert abs(lever) == pytest.approx(min(abs(p_free @ x), max_lever))
        # Still on the box outline, on the same face as before.
        on_x = abs(abs(p[0]) - size[0] / 2) < 1e-12
        on_y = abs(abs(p[1]) - size[1] / 2) < 1e-12
        assert on_x or on_y
        assert dut.face_left == free.face_left
    assert dut.face_left == dut.face_right
