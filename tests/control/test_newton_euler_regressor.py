"""Tests of the NumPy Newton-Euler regressor (P2 eq. 16-17) against the
AutoDiff reference and against Drake's own dynamics."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    MultibodyForces,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
    WeldJoint,
)

from push_servo.control.newton_euler_regressor import (
    NewtonEulerRegressor,
    body_regressor,
)
from push_servo.control.regressor import (
    ArmRegressor,
    arm_joints,
    perturb_parameters,
    regressor_bodies,
    set_parameters,
    true_parameters,
)
from push_servo.control.regressor_autodiff import AutoDiffArmRegressor
from push_servo.scene.builder import MakeArmControlPlant
from push_servo.scene.scenario import ArmConfig

TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def iiwa_tool():
    """(plant, instance) of the controller's plant: the iiwa14 welded to
    the world at iiwa_link_0, with the pushing tool on the flange."""
    config = ArmConfig()
    plant = MakeArmControlPlant(arm_config=config)
    return plant, plant.GetModelInstanceByName(config.name)


@pytest.fixture(params=["chain", "iiwa", "iiwa_tool"])
def any_arm(request, chain, iiwa, iiwa_tool):
    return {
        "chain": (chain[0], chain[1]),
        "iiwa": iiwa,
        "iiwa_tool": iiwa_tool,
    }[request.param]


def _states(rng, n, count):
    for _ in range(count):
        q, v, v_r, vdot_r = (rng.uniform(-2.0, 2.0, n) for _ in range(4))
        yield q, 2.0 * v, 2.0 * v_r, 5.0 * vdot_r


def _v_indices(plant, instance):
    joints = arm_joints(plant=plant, model_instance=instance)
    return np.array([j.velocity_start() for j in joints])


def test_tool_is_a_body_of_theta(iiwa_tool):
    plant, instance = iiwa_tool
    names = [
        b.name() for b in regressor_bodies(plant=plant, model_instance=instance)
    ]
    assert names[-1] == "tool_body" and len(names) == 8


def test_matches_autodiff_reference(any_arm):
    """The whole Y_r at many random states, to 1e-9 of its scale."""
    plant, instance = any_arm
    dut = ArmRegressor(plant=plant, model_instance=instance)
    reference = AutoDiffArmRegressor(plant=plant, model_instance=instance)
    rng = np.random.default_rng(10)
    for q, v, v_r, vdot_r in _states(rng, dut.num_joints, 40):
        Y = dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
        expected = reference.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
        assert Y.shape == expected.shape == (dut.num_joints, dut.num_parameters)
        scale = np.abs(expected).max()
        assert np.abs(Y - expected).max() <= TOLERANCE * scale


def test_reference_does_not_use_the_kernel(iiwa_tool):
    """The AutoDiff reference computes Y_r from Drake alone: without the
    Newton-Euler regressor it inherits, it gives the same matrix."""
    plant, instance = iiwa_tool
    dut = ArmRegressor(plant=plant, model_instance=instance)
    reference = AutoDiffArmRegressor(plant=plant, model_instance=instance)
    reference._newton_euler = None
    rng = np.random.default_rng(17)
    q, v, v_r, vdot_r = next(_states(rng, dut.num_joints, 1))
    Y = reference.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
    expected = dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
    assert np.abs(Y - expected).max() <= TOLERANCE * np.abs(expected).max()


def _drake_rhs(plant, context, instance, *, q, v, v_r, vdot_r):
    """M vdot_r + C(q, v) v_r + g + B v_r from Drake: CalcMassMatrix, the
    polarized CalcBiasTerm, CalcGravityGeneralizedForces, joint damping;
    with the parameters held in context."""
    idx = _v_indices(plant, instance)
    B = np.diag(
        [
            j.GetDamping(context)
            for j in arm_joints(plant=plant, model_instance=instance)
        ]
    )
    plant.SetPositions(context, instance, q)
    M = plant.CalcMassMatrix(context)[np.ix_(idx, idx)]
    g = -plant.CalcGravityGeneralizedForces(context)[idx]
    plant.SetVelocities(context, instance, 0.5 * (v + v_r))
    c_plus = plant.CalcBiasTerm(context)[idx]
    plant.SetVelocities(context, instance, 0.5 * (v - v_r))
    c_minus = plant.CalcBiasTerm(context)[idx]
    return M @ vdot_r + (c_plus - c_minus) + g + B @ v_r


def test_matches_drake_dynamics(any_arm):
    """Y_r theta = M vdot_r + C(q, v) v_r + g + B v_r with Drake's M
    (CalcMassMatrix), C v_r by polarization of CalcBiasTerm, g
    (CalcGravityGeneralizedForces) and the joint damping, for the true
    parameters and for parameters 30 % off written into the plant."""
    plant, instance = any_arm
    dut = ArmRegressor(plant=plant, model_instance=instance)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(11)
    theta_true = true_parameters(
        plant=plant, context=context, model_instance=instance
    )
    theta_off = perturb_parameters(
        theta=theta_true, rng=rng, error=0.3, num_bodies=dut.num_bodies
    )
    for theta in (theta_true, theta_off):
        set_parameters(
            plant=plant,
            context=context,
            model_instance=instance,
            theta=theta,
        )
        for q, v, v_r, vdot_r in _states(rng, dut.num_joints, 10):
            expected = _drake_rhs(
                plant, context, instance, q=q, v=v, v_r=v_r, vdot_r=vdot_r
            )
            Y = dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
            error = np.abs(Y @ theta - expected).max()
            assert error <= TOLERANCE * np.abs(expected).max()
        # theta is not the rigid-body dynamics of the other parameters.
        other = theta_off if theta is theta_true else theta_true
        assert np.abs(Y @ other - expected).max() > 1e-3


def test_one_pass_is_inverse_dynamics(any_arm):
    """Y_ID theta = CalcInverseDynamics with gravity (no damping) and
    without gravity; calc is the polarized difference of two passes."""
    plant, instance = any_arm
    joints = arm_joints(plant=plant, model_instance=instance)
    bodies = regressor_bodies(plant=plant, model_instance=instance)
    dut = NewtonEulerRegressor(plant=plant, joints=joints, bodies=bodies)
    context = plant.CreateDefaultContext()
    theta = true_parameters(
        plant=plant, context=context, model_instance=instance
    )[: 10 * len(bodies)]
    idx = _v_indices(plant, instance)
    rng = np.random.default_rng(12)
    for q, v, v_r, vdot_r in _states(rng, len(joints), 5):
        plant.SetPositions(context, instance, q)
        plant.SetVelocities(context, instance, v)
        vdot = np.zeros(plant.num_velocities())
        vdot[idx] = vdot_r
        for gravity in (True, False):
            forces = MultibodyForces(plant)
            if gravity:
                # Gravity as an applied generalized force: ID - tau_g.
                forces.mutable_generalized_forces()[:] = (
                    plant.CalcGravityGeneralizedForces(context)
                )
            tau = plant.CalcInverseDynamics(context, vdot, forces)[idx]
            tau -= _rotor_term(plant, context, instance, vdot_r)
            Y = dut.calc_inverse_dynamics(
                q=q, v=v, vdot=vdot_r, gravity=gravity
            )
            assert (
                np.abs(Y @ theta - tau).max() <= TOLERANCE * np.abs(tau).max()
            )
        plus = dut.calc_inverse_dynamics(
            q=q, v=0.5 * (v + v_r), vdot=vdot_r, gravity=True
        )
        minus = dut.calc_inverse_dynamics(
            q=q, v=0.5 * (v - v_r), vdot=np.zeros(len(joints)), gravity=False
        )
        Y = dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
        np.testing.assert_allclose(
            Y, plus - minus, rtol=0, atol=1e-12 * np.abs(Y).max()
        )


def _rotor_term(plant, context, instance, vdot_r):
    """The reflected rotor inertias' torque inside Drake's M vdot."""
    reflected = true_parameters(
        plant=plant, context=context, model_instance=instance
    )[-len(vdot_r) :]
    return reflected * vdot_r


def test_body_regressor_is_the_newton_euler_equations():
    """[n; f] about Bo from the centre-of-mass form, for a random body."""
    rng = np.random.default_rng(13)
    mass = 2.5
    c = rng.uniform(-0.2, 0.2, 3)
    A = rng.normal(size=(3, 3))
    I_cm = A @ A.T + 0.1 * np.eye(3)
    I_o = I_cm + mass * (c @ c * np.eye(3) - np.outer(c, c))
    phi = np.array(
        [mass, *(mass * c), *np.diag(I_o), I_o[0, 1], I_o[0, 2], I_o[1, 2]]
    )
    w, wdot, a = (rng.normal(size=3) for _ in range(3))
    a_cm = a + np.cross(wdot, c) + np.cross(w, np.cross(w, c))
    f = mass * a_cm
    n = I_cm @ wdot + np.cross(w, I_cm @ w) + np.cross(c, f)
    A6 = body_regressor(omega=w, omegadot=wdot, a=a)
    np.testing.assert_allclose(A6 @ phi, np.concatenate([n, f]), atol=1e-12)


def _chain_plant(*, gravity=None, second="revolute", base=False, finger=False):
    """World -> [base, revolute of another instance] -> link_0 -> link_1
    (second joint revolute or prismatic) [-> finger of another instance,
    revolute] and a welded tool."""
    plant = MultibodyPlant(0.0)
    if gravity is not None:
        plant.mutable_gravity_field().set_gravity_vector(gravity)
    arm = plant.AddModelInstance("arm")
    other = plant.AddModelInstance("other")
    inertia = SpatialInertia.SolidBoxWithMass(1.5, 0.1, 0.2, 0.3)
    parent = plant.world_body()
    if base:
        base_link = plant.AddRigidBody("base_link", other, inertia)
        plant.AddJoint(
            RevoluteJoint(
                "base_joint",
                parent.body_frame(),
                base_link.body_frame(),
                [0.0, 0.0, 1.0],
            )
        )
        parent = base_link
    link_0 = plant.AddRigidBody("link_0", arm, inertia)
    plant.AddJoint(
        RevoluteJoint(
            "joint_0",
            parent.body_frame(),
            link_0.body_frame(),
            [0.0, 0.6, 0.8],
            damping=0.2,
        )
    )
    link_1 = plant.AddRigidBody("link_1", arm, inertia)
    kind = RevoluteJoint if second == "revolute" else PrismaticJoint
    plant.AddJoint(
        kind(
            "joint_1", link_0.body_frame(), link_1.body_frame(), [1.0, 0.0, 0.0]
        )
    )
    tool = plant.AddRigidBody("tool", other, inertia)
    plant.AddJoint(
        WeldJoint(
            "tool_weld",
            link_1.body_frame(),
            tool.body_frame(),
            RigidTransform([0.1, 0.0, 0.3]),
        )
    )
    if finger:
        finger_body = plant.AddRigidBody("finger", other, inertia)
        plant.AddJoint(
            RevoluteJoint(
                "finger_joint",
                tool.body_frame(),
                finger_body.body_frame(),
                [0.0, 1.0, 0.0],
            )
        )
    plant.Finalize()
    return plant, arm


def test_gravity_from_the_plant():
    """A tilted, stronger gravity field is read from the plant."""
    plant, instance = _chain_plant(gravity=[1.0, -2.0, -12.0])
    dut = ArmRegressor(plant=plant, model_instance=instance)
    context = plant.CreateDefaultContext()
    theta = true_parameters(
        plant=plant, context=context, model_instance=instance
    )
    rng = np.random.default_rng(14)
    for q, v, v_r, vdot_r in _states(rng, 2, 5):
        expected = _drake_rhs(
            plant, context, instance, q=q, v=v, v_r=v_r, vdot_r=vdot_r
        )
        Y = dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
        assert (
            np.abs(Y @ theta - expected).max()
            <= TOLERANCE * np.abs(expected).max()
        )
    # And it matters: at rest, Y theta is g of this field only.
    zero = np.zeros(2)
    Y = dut.calc(q=zero, v=zero, v_r=zero, vdot_r=zero)
    plant.SetPositions(context, instance, zero)
    g = -plant.CalcGravityGeneralizedForces(context)
    np.testing.assert_allclose(Y @ theta, g, rtol=1e-12)
    assert abs(g[0]) > 0.1


@pytest.mark.parametrize(
    "options, message",
    [
        (dict(second="prismatic"), "prismatic"),
        (dict(base=True), "base_link"),
        (dict(finger=True), "finger_joint"),
    ],
)
def test_unsupported_joints_raise(options, message):
    plant, instance = _chain_plant(**options)
    with pytest.raises(ValueError, match=message):
        ArmRegressor(plant=plant, model_instance=instance)


def test_cache_follows_q(iiwa_tool):
    """The kinematics cached for one q are not reused for another, also
    when the caller changes its q array in place."""
    plant, instance = iiwa_tool
    dut = ArmRegressor(plant=plant, model_instance=instance)
    fresh = ArmRegressor(plant=plant, model_instance=instance)
    rng = np.random.default_rng(15)
    (q, v, v_r, vdot_r), (q2, *_) = _states(rng, 7, 2)
    Y1 = dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
    q_before = q.copy()
    q[:] = q2
    Y2 = dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
    np.testing.assert_array_equal(
        Y2, fresh.calc(q=q2, v=v, v_r=v_r, vdot_r=vdot_r)
    )
    assert np.abs(Y2 - Y1).max() > 1e-3
    np.testing.assert_array_equal(
        dut.calc(q=q_before, v=v, v_r=v_r, vdot_r=vdot_r), Y1
    )


def test_out_argument(iiwa):
    plant, instance = iiwa
    joints = arm_joints(plant=plant, model_instance=instance)
    bodies = regressor_bodies(plant=plant, model_instance=instance)
    dut = NewtonEulerRegressor(plant=plant, joints=joints, bodies=bodies)
    rng = np.random.default_rng(16)
    q, v, v_r, vdot_r = next(_states(rng, 7, 1))
    Y = dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
    big = np.full((7, 75), np.nan)
    result = dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r, out=big[:, 2:72])
    np.testing.assert_array_equal(big[:, 2:72], Y)
    assert np.isnan(big[:, :2]).all() and np.isnan(big[:, 72:]).all()
    assert np.shares_memory(result, big)
    with pytest.raises(ValueError, match="shape"):
        dut.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r, out=big[:, 2:73])
