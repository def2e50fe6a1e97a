"""Tests for push_servo.stereo.rig (P2 sec. II-B)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from push_servo.stereo.rig import StereoRig, perturb_rig, project_points


def test_projection_matrices_follow_p2(true_rig):
    P_Cl, P_Cr = true_rig.projection_matrices()
    np.testing.assert_allclose(P_Cl[:, :3], true_rig.K_l, atol=0)
    np.testing.assert_allclose(P_Cl[:, 3], 0.0, atol=0)
    # Each camera centre is the null vector of its projection matrix.
    np.testing.assert_allclose(P_Cl @ [0, 0, 0, 1], 0.0, atol=1e-12)
    c_r = np.append(true_rig.p_ClCr, 1.0)
    np.testing.assert_allclose(P_Cr @ c_r, 0.0, atol=1e-9)
    # P_Cr = K_r [R t] with [R t] the inverse of the right camera pose.
    np.testing.assert_allclose(
        P_Cr[:, :3], true_rig.K_r @ true_rig.R_ClCr.T, atol=1e-12
    )


def test_project_points_matches_drake_transform(true_rig):
    rng = np.random.default_rng(0)
    p_ClQ = rng.uniform([-0.3, -0.3, 1.0], [0.3, 0.3, 1.8], size=(20, 3))
    X_ClCr = RigidTransform(RotationMatrix(true_rig.R_ClCr), true_rig.p_ClCr)
    p_CrQ = (X_ClCr.inverse().GetAsMatrix4() @ np.c_[p_ClQ, np.ones(20)].T).T
    uv_r_expected = (p_CrQ[:, :3] @ true_rig.K_r.T)[:, :2] / p_CrQ[:, 2:3]
    uv_l_expected = (p_ClQ @ true_rig.K_l.T)[:, :2] / p_ClQ[:, 2:3]
    uv_l, uv_r = project_points(rig=true_rig, p_ClQ=p_ClQ)
    np.testing.assert_allclose(uv_l, uv_l_expected, rtol=1e-12)
    np.testing.assert_allclose(uv_r, uv_r_expected, rtol=1e-12)
    uv_l0, uv_r0 = project_points(rig=true_rig, p_ClQ=p_ClQ[0])
    assert uv_l0.shape == (2,)
    np.testing.assert_allclose(uv_r0, uv_r_expected[0], rtol=1e-12)


def test_side_by_side_baseline_along_x():
    K = np.diag([500.0, 500.0, 1.0])
    rig = StereoRig.side_by_side(K_l=K, K_r=K, baseline=0.12)
    assert rig.baseline == pytest.approx(0.12)
    np.testing.assert_allclose(rig.p_CrCl, [-0.12, 0, 0], atol=1e-15)
    # A point straight ahead of the left camera has disparity f b / z.
    uv_l, uv_r = project_points(rig=rig, p_ClQ=[0.0, 0.0, 1.5])
    assert uv_l[0] - uv_r[0] == pytest.approx(500.0 * 0.12 / 1.5)


def test_perturb_rig_bounds(true_rig):
    error = 0.05
    rng = np.random.default_rng(3)
    ratios = []
    for _ in range(50):
        nominal = perturb_rig(rig=true_rig, error=error, rng=rng)
        for K, K0 in ((nominal.K_l, true_rig.K_l), (nominal.K_r, true_rig.K_r)):
            idx = ([0, 1, 0, 1], [0, 1, 2, 2])
            ratios.extend(K[idx] / K0[idx])
            assert K[0, 1] == 0.0 and K[2, 2] == 1.0
        ratios.append(nominal.baseline / true_rig.baseline)
        np.testing.assert_allclose(nominal.R_ClCr, true_rig.R_ClCr)
        # Baseline direction is kept.
        np.testing.assert_allclose(
            nominal.p_ClCr / nominal.baseline,
            true_rig.p_ClCr / true_rig.baseline,
            atol=1e-12,
        )
    ratios = np.array(ratios)
    assert np.all(np.abs(ratios - 1.0) <= error + 1e-12)
    # Off by a real amount, not only at the edges.
    assert np.std(ratios) > 0.3 * error / np.sqrt(3.0)
    same = perturb_rig(rig=true_rig, error=0.0, rng=rng)
    np.testing.assert_allclose(same.K_l, true_rig.K_l)
    np.testing.assert_allclose(same.p_ClCr, true_rig.p_ClCr)
    with pytest.raises(ValueError, match="error"):
        perturb_rig(rig=true_rig, error=1.5, rng=rng)
    # The principal point can be given its own (smaller) bound.
    exact_centres = perturb_rig(
        rig=true_rig, error=0.05, rng=rng, principal_point_error=0.0
    )
    np.testing.assert_allclose(exact_centres.K_r[:2, 2], true_rig.K_r[:2, 2])
    assert not np.allclose(exact_centres.K_r[0, 0], true_rig.K_r[0, 0])


def test_rig_rejects_bad_shapes():
    with pytest.raises(ValueError, match="K_l"):
        StereoRig(
            K_l=np.eye(2), K_r=np.eye(3), R_ClCr=np.eye(3), p_ClCr=[0.1, 0, 0]
        )
    with pytest.raises(ValueError, match="rotation"):
        StereoRig(
            K_l=np.eye(3),
            K_r=np.eye(3),
            R_ClCr=2 * np.eye(3),
            p_ClCr=[0.1, 0, 0],
        )
