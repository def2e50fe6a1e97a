"""Tests for push_servo.stereo.visual_space (P2 eq. 2-14, Remark 1)."""

import numpy as np
import pytest
from stereo_test_helpers import rotation_about, sample_box, world_to_camera

from push_servo.stereo.visual_space import (
    VirtualCameras,
    calc_J_alpha,
    calc_J_img,
    calc_J_s,
    calc_J_v,
    check_virtual_cameras,
    choose_virtual_cameras,
    det_J_v,
    predict_visual_position,
    project_virtual_camera_1,
    project_virtual_camera_2,
    singularity_numerator,
    to_visual_frame,
    visual_position,
)

R_VCl = rotation_about([1.0, 0.2, 0.0], 0.3)


def central_difference(f, x, h):
    x = np.asarray(x, dtype=float)
    columns = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = h
        columns.append((f(x + dx) - f(x - dx)) / (2 * h))
    return np.column_stack(columns)


def workspace_V(camera_pose, workspace_W):
    corners = (
        np.array(np.meshgrid(*zip(*workspace_W, strict=True), indexing="ij"))
        .reshape(3, -1)
        .T
    )
    p_V = to_visual_frame(
        cameras=VirtualCameras(
            R_VCl=R_VCl, f_beta=1, lam=1, o11=0, o12=0, o21=0, o22=0
        ),
        p_ClQ=world_to_camera(corners, *camera_pose),
    )
    return p_V.min(axis=0), p_V.max(axis=0)


@pytest.fixture
def cameras(camera_pose, workspace_W):
    p_V_min, p_V_max = workspace_V(camera_pose, workspace_W)
    return choose_virtual_cameras(
        p_V_min=p_V_min,
        p_V_max=p_V_max,
        f_beta=600.0,
        R_VCl=R_VCl,
        cx=320.0,
        cy=240.0,
    )


@pytest.fixture
def points_V(cameras, camera_pose, workspace_W):
    rng = np.random.default_rng(5)
    p_WQ = sample_box(rng, *workspace_W, 50)
    return to_visual_frame(
        cameras=cameras, p_ClQ=world_to_camera(p_WQ, *camera_pose)
    )


def test_visual_position_is_eq8_of_the_two_virtual_cameras(cameras, points_V):
    X_s = visual_position(cameras=cameras, p_VQ=points_V)
    x, y, z = points_V.T
    c = cameras
    # Eq. (8) with theta = 0, P2 footnote 7: rho = [cx, cx, cy].
    expected = np.column_stack(
        [
            c.f_beta * (x - c.o11) / (c.lam - y) + c.cx,
            c.f_beta * (y - c.o21) / (x + c.lam) + c.cx,
            c.f_beta * (z - c.o22) / (x + c.lam) + c.cy,
        ]
    )
    np.testing.assert_allclose(X_s, expected, rtol=1e-12)
    p_v1 = project_virtual_camera_1(cameras=cameras, p_VQ=points_V)
    p_v2 = project_virtual_camera_2(cameras=cameras, p_VQ=points_V)
    np.testing.assert_allclose(X_s[:, 0], p_v1[:, 0], rtol=1e-12)
    np.testing.assert_allclose(X_s[:, 1:], p_v2, rtol=1e-12)
    # A point on camera 1's optical axis images at its principal point.
    on_axis = np.array([c.o11, 0.0, c.o12])
    np.testing.assert_allclose(
        project_virtual_camera_1(cameras=c, p_VQ=on_axis), [c.cx, c.cy]
    )


def test_eq6_with_roll(cameras, points_V):
    rolled = VirtualCameras(
        R_VCl=cameras.R_VCl,
        f_beta=cameras.f_beta,
        lam=cameras.lam,
        o11=cameras.o11,
        o12=cameras.o12,
        o21=cameras.o21,
        o22=cameras.o22,
        cx=cameras.cx,
        cy=cameras.cy,
        theta=0.2,
    )
    p_v1 = project_virtual_camera_1(cameras=rolled, p_VQ=points_V)
    x, y = points_V[:, 0], points_V[:, 1]
    # Eq. (6)-(7): x_v1 = g1 (x - o11)/(lam - y) - g2 y_v1 + g3.
    g1 = rolled.f_beta / np.cos(rolled.theta)
    g2 = np.tan(rolled.theta)
    g3 = rolled.cx + rolled.cy * g2
    x_v1 = g1 * (x - rolled.o11) / (rolled.lam - y) - g2 * p_v1[:, 1] + g3
    np.testing.assert_allclose(p_v1[:, 0], x_v1, rtol=1e-12)
    with pytest.raises(ValueError, match="theta"):
        calc_J_alpha(cameras=rolled, p_VQ=points_V[0])


def test_J_v_and_J_alpha_match_finite_differences(cameras, points_V):
    def g(p_V):
        X_s = visual_position(cameras=cameras, p_VQ=p_V)
        return (X_s - [cameras.cx, cameras.cx, cameras.cy]) / cameras.f_beta

    J_v = calc_J_v(cameras=cameras, p_VQ=points_V)
    J_alpha = calc_J_alpha(cameras=cameras, p_VQ=points_V)
    assert J_v.shape == (len(points_V), 3, 3)
    for k, p_V in enumerate(points_V[:10]):
        fd = central_difference(g, p_V, 1e-6)
        np.testing.assert_allclose(J_v[k], fd, rtol=1e-6, atol=1e-8)
        fd_s = central_difference(
            lambda p: visual_position(cameras=cameras, p_VQ=p), p_V, 1e-6
        )
        np.testing.assert_allclose(J_alpha[k], fd_s, rtol=1e-6, atol=1e-5)


def test_J_img_matches_finite_differences_in_world(
    cameras, camera_pose, workspace_W
):
    R_ClW, p_ClWo = camera_pose

    def X_s_of_world(p_WQ):  # eq. (11) then eq. (8)
        p_ClQ = world_to_camera(p_WQ, R_ClW, p_ClWo)
        return visual_position(
            cameras=cameras, p_VQ=to_visual_frame(cameras=cameras, p_ClQ=p_ClQ)
        )

    rng = np.random.default_rng(6)
    for p_WQ in sample_box(rng, *workspace_W, 10):
        p_VQ = to_visual_frame(
            cameras=cameras, p_ClQ=world_to_camera(p_WQ, R_ClW, p_ClWo)
        )
        J_img = calc_J_img(cameras=cameras, p_VQ=p_VQ, R_ClW=R_ClW)
        fd = central_difference(X_s_of_world, p_WQ, 1e-6)
        np.testing.assert_allclose(J_img, fd, rtol=1e-6, atol=1e-5)


def chain_p_W(q):
    """A yaw-pitch-pitch arm: the tool point in W."""
    l1, l2, h0 = 0.45, 0.40, 0.30
    r = l1 * np.cos(q[1]) + l2 * np.cos(q[1] + q[2])
    h = h0 + l1 * np.sin(q[1]) + l2 * np.sin(q[1] + q[2])
    return np.array([r * np.cos(q[0]), r * np.sin(q[0]), h])


def chain_J(q):
    """Analytic translational Jacobian of chain_p_W."""
    l1, l2 = 0.45, 0.40
    s1, c1 = np.sin(q[1]), np.cos(q[1])
    s12, c12 = np.sin(q[1] + q[2]), np.cos(q[1] + q[2])
    r = l1 * c1 + l2 * c12
    dr = np.array([0.0, -l1 * s1 - l2 * s12, -l2 * s12])
    dh = np.array([0.0, l1 * c1 + l2 * c12, l2 * c12])
    c0, s0 = np.cos(q[0]), np.sin(q[0])
    return np.vstack(
        [
            dr * c0 + np.array([-r * s0, 0, 0]),
            dr * s0 + np.array([r * c0, 0, 0]),
            dh,
        ]
    )


def test_J_s_matches_finite_differences_through_a_chain(cameras, camera_pose):
    R_ClW, p_ClWo = camera_pose

    def X_s_of_q(q):
        p_ClQ = world_to_camera(chain_p_W(q), R_ClW, p_ClWo)
        return visual_position(
            cameras=cameras, p_VQ=to_visual_frame(cameras=cameras, p_ClQ=p_ClQ)
        )

    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform([-0.6, -0.2, -1.5], [0.6, 0.4, -0.6])
        np.testing.assert_allclose(
            chain_J(q), central_difference(chain_p_W, q, 1e-6), atol=1e-8
        )
        p_VQ = to_visual_frame(
            cameras=cameras,
            p_ClQ=world_to_camera(chain_p_W(q), R_ClW, p_ClWo),
        )
        J_img = calc_J_img(cameras=cameras, p_VQ=p_VQ, R_ClW=R_ClW)
        J_s = calc_J_s(J_img=J_img, Jv_v_WQ=chain_J(q))
        fd = central_difference(X_s_of_q, q, 1e-6)
        np.testing.assert_allclose(J_s, fd, rtol=1e-6, atol=1e-5)


def test_predict_visual_position_is_first_order(cameras, camera_pose):
    R_ClW, p_ClWo = camera_pose

    def X_s_of_q(q):
        p_ClQ = world_to_camera(chain_p_W(q), R_ClW, p_ClWo)
        return visual_position(
            cameras=cameras, p_VQ=to_visual_frame(cameras=cameras, p_ClQ=p_ClQ)
        )

    q = np.array([0.2, 0.1, -1.0])
    qdot = np.array([0.3, -0.2, 0.4])
    p_VQ = to_visual_frame(
        cameras=cameras, p_ClQ=world_to_camera(chain_p_W(q), R_ClW, p_ClWo)
    )
    J_s = calc_J_s(
        J_img=calc_J_img(cameras=cameras, p_VQ=p_VQ, R_ClW=R_ClW),
        Jv_v_WQ=chain_J(q),
    )
    errors = []
    for dt in (0.04, 0.02, 0.01):
        predicted = predict_visual_position(
            X_s_measured=X_s_of_q(q), J_s=J_s, qdot=qdot, dt=dt
        )
        truth = X_s_of_q(q + qdot * dt)
        errors.append(np.linalg.norm(predicted - truth))
        # Much better than holding the last measurement.
        assert errors[-1] < 0.1 * np.linalg.norm(truth - X_s_of_q(q))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 4.0, rtol=0.15)  # O(dt^2) error


def test_det_J_v_closed_form_and_singular_plane(cameras, points_V):
    np.testing.assert_allclose(
        det_J_v(cameras=cameras, p_VQ=points_V),
        np.linalg.det(calc_J_v(cameras=cameras, p_VQ=points_V)),
        rtol=1e-10,
    )
    # Points on the vertical plane through both virtual optical centres.
    c1, c2 = cameras.p_VC1, cameras.p_VC2
    rng = np.random.default_rng(8)
    s = rng.uniform(0.2, 0.8, 20)
    on_plane = c2 + s[:, None] * (c1 - c2)
    on_plane[:, 2] = rng.uniform(-1.0, 1.0, 20)
    np.testing.assert_allclose(
        singularity_numerator(cameras=cameras, p_VQ=on_plane), 0, atol=1e-12
    )
    sv = np.linalg.svd(calc_J_v(cameras=cameras, p_VQ=on_plane))[1]
    assert np.all(sv[:, 2] < 1e-12 * sv[:, 0])


def test_remark1_printed_conditions():
    lam = 0.8
    base = dict(R_VCl=np.eye(3), f_beta=500.0, lam=lam, o12=0.1, o22=-0.2)
    rng = np.random.default_rng(9)
    p_V = rng.uniform(-0.5, 0.5, size=(30, 3))
    # 1) o11 = -lam and o21 = lam: singular everywhere.
    coincident = VirtualCameras(o11=-lam, o21=lam, **base)
    sv = np.linalg.svd(calc_J_v(cameras=coincident, p_VQ=p_V))[1]
    assert np.all(sv[:, 2] < 1e-12 * sv[:, 0])
    # 2) x_V = -lam, y_V = o21 is camera 2's optical centre: N = 0 there.
    cams = VirtualCameras(o11=1.3, o21=1.1, **base)
    assert singularity_numerator(
        cameras=cams, p_VQ=[-lam, 1.1, 0.3]
    ) == pytest.approx(0.0, abs=1e-12)
    # 3) as printed, x_V = o11, y_V = -lam, J_v is regular; the zero of N
    # is at y_V = +lam (camera 1's optical centre).
    printed = np.array([1.3, -lam, 0.3])
    assert abs(singularity_numerator(cameras=cams, p_VQ=printed)) > 0.5
    assert np.linalg.cond(calc_J_v(cameras=cams, p_VQ=printed)) < 1e3
    assert singularity_numerator(
        cameras=cams, p_VQ=[1.3, lam, 0.3]
    ) == pytest.approx(0.0, abs=1e-12)


def test_J_img_full_rank_over_workspace_with_remark1_rule(
    cameras, camera_pose, workspace_W
):
    R_ClW, p_ClWo = camera_pose
    assert cameras.o11 == cameras.o21 > cameras.lam  # Remark 1's rule
    rng = np.random.default_rng(10)
    p_WQ = sample_box(rng, *workspace_W, 2000)
    p_VQ = to_visual_frame(
        cameras=cameras, p_ClQ=world_to_camera(p_WQ, R_ClW, p_ClWo)
    )
    assert np.max(np.abs(p_VQ[:, :2])) < cameras.lam
    J_img = calc_J_img(cameras=cameras, p_VQ=p_VQ, R_ClW=R_ClW)
    assert np.all(np.linalg.matrix_rank(J_img) == 3)
    assert np.max(np.linalg.cond(J_img)) < 100.0
    assert np.all(det_J_v(cameras=cameras, p_VQ=p_VQ) > 0.0)


def test_check_virtual_cameras_refuses_bad_choices():
    p_V_min = np.array([-0.4, -0.4, 1.0])
    p_V_max = np.array([0.4, 0.4, 1.8])
    base = dict(R_VCl=np.eye(3), f_beta=600.0, o12=1.4, o22=1.4)
    good = VirtualCameras(lam=0.8, o11=1.2, o21=1.2, **base)
    worst = check_virtual_cameras(
        cameras=good, p_V_min=p_V_min, p_V_max=p_V_max
    )
    assert 1.0 <= worst < 100.0
    cases = [
        # lam inside the workspace: a focal plane cuts it.
        (VirtualCameras(lam=0.3, o11=0.5, o21=0.5, **base), "focal plane"),
        # Centres at (lam, lam) and (-lam, -lam): singular plane x_V = y_V.
        (
            VirtualCameras(lam=0.8, o11=0.8, o21=-0.8, **base),
            "det\\(J_v\\) = 0",
        ),
        # Remark 1 condition 1: coincident optical centres.
        (
            VirtualCameras(lam=0.8, o11=-0.8, o21=0.8, **base),
            "det\\(J_v\\) = 0",
        ),
    ]
    for cameras, reason in cases:
        with pytest.raises(ValueError, match=reason) as info:
            check_virtual_cameras(
                cameras=cameras, p_V_min=p_V_min, p_V_max=p_V_max
            )
        message = str(info.value)
        assert "\n" not in message and "virtual cameras rejected" in message
    # Close to, but not crossing, the singular plane: near-singular.
    near = VirtualCameras(lam=0.8, o11=0.8, o21=-0.8, **base)
    with pytest.raises(ValueError, match="near-singular"):
        check_virtual_cameras(
            cameras=near,
            p_V_min=[0.005, -0.4, 1.0],
            p_V_max=[0.4, 0.0, 1.8],
        )
    with pytest.raises(ValueError, match="p_V_min <= p_V_max"):
        check_virtual_cameras(cameras=good, p_V_min=p_V_max, p_V_max=p_V_min)
