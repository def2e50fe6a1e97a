"""Tests of the rigid-body regressor Y_r (P2 eq. 17)."""

import numpy as np
import pytest
from pydrake.autodiffutils import (
    ExtractGradient,
    ExtractValue,
    InitializeAutoDiff,
)
from pydrake.multibody.tree import MultibodyForces

from push_servo.control.regressor import (
    ArmRegressor,
    arm_joints,
    perturb_parameters,
    regressor_bodies,
    set_parameters,
    true_parameters,
)


def _v_indices(plant, instance):
    return np.array(
        [
            j.velocity_start()
            for j in arm_joints(plant=plant, model_instance=instance)
        ]
    )


def _random_state(rng, n):
    return [rng.uniform(-1.5, 1.5, n) for _ in range(4)]


def _mass_matrix_and_gradient(plant, instance, q):
    """M(q) of the arm and dM[k, j, i] = dM_kj / dq_i, by AutoDiff of
    CalcMassMatrix (Drake's composite-body algorithm, not the regressor's
    inverse dynamics)."""
    ad_plant = plant.ToAutoDiffXd()
    context = ad_plant.CreateDefaultContext()
    ad_plant.SetPositions(context, instance, InitializeAutoDiff(q).ravel())
    M_ad = ad_plant.CalcMassMatrix(context)
    idx = _v_indices(plant, instance)
    nv = plant.num_velocities()
    dM = ExtractGradient(M_ad).reshape((nv, nv, len(q)), order="F")
    M = ExtractValue(M_ad)
    return M[np.ix_(idx, idx)], dM[np.ix_(idx, idx, np.arange(len(q)))]


def _christoffel_C(dM, qdot):
    """C_kj = sum_i Gamma_kij qdot_i, Gamma_kij = (dM_kj/dq_i + dM_ki/dq_j
    - dM_ij/dq_k) / 2."""
    Gamma = 0.5 * (
        dM + np.transpose(dM, (0, 2, 1)) - np.transpose(dM, (2, 1, 0))
    )
    return np.einsum("kji,i->kj", Gamma, qdot)


def _gravity_and_damping(plant, instance, q):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, instance, q)
    idx = _v_indices(plant, instance)
    g = -plant.CalcGravityGeneralizedForces(context)[idx]
    B = np.diag(
        [
            j.GetDamping(context)
            for j in arm_joints(plant=plant, model_instance=instance)
        ]
    )
    return g, B


def test_regressor_matches_independent_dynamics(arm):
    """Y_r theta = M qdd_r + C(q, qdot) qdot_r + g + B qdot_r, with the
    Christoffel C from AutoDiff derivatives of the mass matrix."""
    plant, instance = arm
    dut = ArmRegressor(plant=plant, model_instance=instance)
    theta = true_parameters(
        plant=plant,
        context=plant.CreateDefaultContext(),
        model_instance=instance,
    )
    rng = np.random.default_rng(0)
    n = dut.num_joints
    for _ in range(4):
        q, qdot, qdot_r, qddot_r = _random_state(rng, n)
        M, dM = _mass_matrix_and_gradient(plant, instance, q)
        C = _christoffel_C(dM, qdot)
        g, B = _gravity_and_damping(plant, instance, q)
        expected = M @ qddot_r + C @ qdot_r + g + B @ qdot_r
        Y = dut.calc(q=q, v=qdot, v_r=qdot_r, vdot_r=qddot_r)
        assert Y.shape == (n, dut.num_parameters)
        error = np.linalg.norm(Y @ theta - expected)
        assert error <= 1e-9 * np.linalg.norm(expected)
        # The Slotine-Li form uses C qdot_r, not C qdot: with qdot_r !=
        # qdot the difference is visible.
        wrong = M @ qddot_r + C @ qdot + g + B @ qdot_r
        assert np.linalg.norm(Y @ theta - wrong) > 1e-3 * np.linalg.norm(wrong)


def test_regressor_equals_inverse_dynamics(arm):
    """At qdot_r = qdot, qddot_r = qddot: Drake's inverse dynamics with
    gravity and joint damping (force elements)."""
    plant, instance = arm
    dut = ArmRegressor(plant=plant, model_instance=instance)
    context = plant.CreateDefaultContext()
    theta = true_parameters(
        plant=plant, context=context, model_instance=instance
    )
    idx = _v_indices(plant, instance)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q, qdot, qddot, _ = _random_state(rng, dut.num_joints)
        plant.SetPositions(context, instance, q)
        plant.SetVelocities(context, instance, qdot)
        forces = MultibodyForces(plant)
        plant.CalcForceElementsContribution(context, forces)
        vdot = np.zeros(plant.num_velocities())
        vdot[idx] = qddot
        expected = plant.CalcInverseDynamics(context, vdot, forces)[idx]
        Y = dut.calc(q=q, v=qdot, v_r=qdot, vdot_r=qddot)
        np.testing.assert_allclose(
            Y @ theta, expected, rtol=0, atol=1e-9 * np.abs(expected).max()
        )


def test_regressor_linear_in_any_parameters(arm):
    """Y_r theta' equals the inverse dynamics of the plant with theta'
    written into its context: checks the parameter ordering, the friction
    and the reflected-inertia columns."""
    plant, instance = arm
    dut = ArmRegressor(plant=plant, model_instance=instance)
    context = plant.CreateDefaultContext()
    theta = true_parameters(
        plant=plant, context=context, model_instance=instance
    )
    theta_p = perturb_parameters(
        theta=theta,
        rng=np.random.default_rng(2),
        error=0.3,
        num_bodies=dut.num_bodies,
    )
    set_parameters(
        plant=plant, context=context, model_instance=instance, theta=theta_p
    )
    np.testing.assert_allclose(
        true_parameters(plant=plant, context=context, model_instance=instance),
        theta_p,
        rtol=1e-12,
        atol=1e-15,
    )
    idx = _v_indices(plant, instance)
    q, qdot, qddot, _ = _random_state(np.random.default_rng(3), dut.num_joints)
    plant.SetPositions(context, instance, q)
    plant.SetVelocities(context, instance, qdot)
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(context, forces)
    vdot = np.zeros(plant.num_velocities())
    vdot[idx] = qddot
    expected = plant.CalcInverseDynamics(context, vdot, forces)[idx]
    Y = dut.calc(q=q, v=qdot, v_r=qdot, vdot_r=qddot)
    np.testing.assert_allclose(
        Y @ theta_p, expected, rtol=0, atol=1e-9 * np.abs(expected).max()
    )
    assert np.abs(Y @ theta - expected).max() > 1e-3


def test_skew_symmetry(arm):
    """w^T (Mdot - 2 C) w = 0 for every w, for the C inside Y_r, with Mdot
    by central differences of M along qdot."""
    plant, instance = arm
    dut = ArmRegressor(plant=plant, model_instance=instance)
    context = plant.CreateDefaultContext()
    theta = true_parameters(
        plant=plant, context=context, model_instance=instance
    )
    idx = _v_indices(plant, instance)
    n = dut.num_joints
    rng = np.random.default_rng(4)

    def mass_matrix(q):
        plant.SetPositions(context, instance, q)
        return plant.CalcMassMatrix(context)[np.ix_(idx, idx)]

    for _ in range(3):
        q, qdot, w, _ = _random_state(rng, n)
        eps = 1e-6
        Mdot = (mass_matrix(q + eps * qdot) - mass_matrix(q - eps * qdot)) / (
            2 * eps
        )
        # C column by column: C e_j = Y(q, qdot, e_j, 0) theta - g - B e_j.
        zero = np.zeros(n)
        g_plus_0 = dut.calc(q=q, v=qdot, v_r=zero, vdot_r=zero) @ theta
        B = np.diag(theta[-2 * n : -n])
        C = np.column_stack(
            [
                dut.calc(q=q, v=qdot, v_r=e, vdot_r=zero) @ theta
                - g_plus_0
                - B @ e
                for e in np.eye(n)
            ]
        )
        S = Mdot - 2 * C
        scale = np.abs(Mdot).max()
        tol = 1e-7 * scale
        assert abs(qdot @ S @ qdot) <= tol * (qdot @ qdot)
        assert abs(w @ S @ w) <= tol * (w @ w)
        assert np.abs(S + S.T).max() <= tol
        # The check is sharp: another factorization of the same bias term,
        # C' = C + u r^T with r orthogonal to qdot (so C' qdot = C qdot),
        # is not skew.
        u = rng.standard_normal(n)
        r = rng.standard_normal(n)
        r -= (r @ qdot) / (qdot @ qdot) * qdot
        C_other = C + np.outer(u, r)
        np.testing.assert_allclose(C_other @ qdot, C @ qdot, atol=1e-12)
        S_other = Mdot - 2 * C_other
        assert np.abs(S_other + S_other.T).max() > 1e3 * tol


def test_true_parameters_layout(chain):
    """theta holds [m, m c, I_BBo_B] per body, then damping, then the
    reflected inertia rotor_inertia * gear_ratio^2."""
    plant, instance, inertias = chain
    context = plant.CreateDefaultContext()
    theta = true_parameters(
        plant=plant, context=context, model_instance=instance
    )
    bodies = regressor_bodies(plant=plant, model_instance=instance)
    assert [b.name() for b in bodies] == [
        "link_0",
        "link_1",
        "link_2",
        "link_3",
        "tool",
    ]
    for k, M in enumerate(inertias):
        p = theta[10 * k : 10 * k + 10]
        mass = M.get_mass()
        c = M.get_com()
        I_o = (
            M.CalcRotationalInertia().CopyToFullMatrix3()
        )  # about Bo, as built
        assert p[0] == pytest.approx(mass)
        np.testing.assert_allclose(p[1:4], mass * c, atol=1e-14)
        np.testing.assert_allclose(
            p[4:10],
            [I_o[0, 0], I_o[1, 1], I_o[2, 2], I_o[0, 1], I_o[0, 2], I_o[1, 2]],
            atol=1e-14,
        )
    n_b = 50
    np.testing.assert_allclose(theta[n_b : n_b + 4], [0.3, 0.4, 0.5, 0.6])
    np.testing.assert_allclose(
        theta[n_b + 4 :],
        [1e-4 * (i + 1) * (30.0 + 10 * i) ** 2 for i in range(4)],
    )
    dut = ArmRegressor(plant=plant, model_instance=instance)
    names = dut.parameter_names()
    assert len(names) == dut.num_parameters == len(theta) == 58
    assert names[0] == "link_0/m" and names[47] == "tool/Ixy"
    assert names[50] == "joint_0/b" and names[-1] == "joint_3/I_r"


def test_perturb_parameters(iiwa):
    plant, instance = iiwa
    context = plant.CreateDefaultContext()
    theta = true_parameters(
        plant=plant, context=context, model_instance=instance
    )
    out = perturb_parameters(theta=theta, rng=np.random.default_rng(5))
    masses = theta[0:70:10]
    new_masses = out[0:70:10]
    assert np.all(new_masses > 0)
    np.testing.assert_allclose(
        np.abs(new_masses / masses - 1.0), 0.2, rtol=1e-12
    )
    np.testing.assert_allclose(np.abs(out[70:] / theta[70:] - 1.0), 0.2)
    # Physically valid: writing it into a context checks the spatial
    # inertias (Drake throws on an invalid one).
    set_parameters(
        plant=plant, context=context, model_instance=instance, theta=out
    )
    again = perturb_parameters(theta=theta, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(out, again)
    same = perturb_parameters(
        theta=theta, rng=np.random.default_rng(5), error=0.0
    )
    np.testing.assert_allclose(same, theta, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError):
        perturb_parameters(theta=theta[:-1], rng=np.random.default_rng(0))
