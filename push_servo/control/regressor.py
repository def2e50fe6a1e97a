"""Rigid-body regressor of an arm's joint-space dynamics (P2 eq. 16-17).

The arm dynamics, P2 eq. (16),

    M(q) qddot + C(q, qdot) qdot + g(q) + B qdot = tau,

are linear in the inertial parameters of the moving links, the viscous
friction coefficients and the reflected rotor inertias. With the Slotine-Li
nominal references qdot_r, qddot_r, P2 eq. (17) writes

    Y_r(q, qdot, qdot_r, qddot_r) theta
        = M(q) qddot_r + C(q, qdot) qdot_r + g(q) + B qdot_r.

Parameter vector theta (its ordering is the public contract of this module):

- for each body k of ``regressor_bodies`` (increasing ``BodyIndex``), ten
  entries ``[m, m*cx, m*cy, m*cz, Ixx, Iyy, Izz, Ixy, Ixz, Iyz]``: the mass,
  the first moment ``m * p_BoBcm_B`` and the rotational inertia ``I_BBo_B``
  about the body origin Bo, expressed in the body frame B (products of
  inertia are the matrix entries, i.e. ``Ixy = -integral(x y dm)``, Drake's
  convention);
- then one viscous friction coefficient b_i per joint dof (Drake's joint
  damping), in the order of the model instance's velocities;
- then one reflected rotor inertia I_r,i per joint dof (Drake's
  ``rotor_inertia * gear_ratio**2``, added to the diagonal of M). It enters
  as ``I_r,i * qddot_r,i`` and is estimated like every other parameter rather
  than treated as a known additive term, which keeps Y_r theta exactly
  linear and the adaptation law (P2 eq. 27) unchanged.

So ``len(theta) = 10 * num_bodies + 2 * num_joints`` (84 for the iiwa14).

The Coriolis matrix C. Drake gives the bias term c(q, v) = C(q, v) v, which
is quadratic in v: c_k = sum_ij Gamma_kij v_i v_j with the Christoffel
symbols of the first kind Gamma_kij = 1/2 (dM_kj/dq_i + dM_ki/dq_j -
dM_ij/dq_k). They are symmetric in (i, j), so the symmetric bilinear form
b(v, w) = sum_ij Gamma_kij v_i w_j is the unique one with b(v, v) = c(v),
and it is what polarization of c returns:

    b(v, w) = c((v + w) / 2) - c((v - w) / 2).

The Christoffel Coriolis matrix is C_kj(q, qdot) = sum_i Gamma_kij qdot_i,
hence C(q, qdot) w = b(qdot, w): the polarized bias term IS the Christoffel
form. For it, (Mdot - 2 C)_kj = sum_i (dM_ij/dq_k - dM_ki/dq_j) qdot_i is
skew-symmetric, so w^T (Mdot - 2 C) w = 0 for every w, which the P2
stability proof (eq. 31-32) needs with w = S_q. The tests build the
Christoffel C independently from finite differences of M and check both
facts.

Computation. The rigid columns come from a recursive Newton-Euler
regressor compiled with Numba (``newton_euler_regressor``): the chain is
read from the plant once, and one evaluation is

    Y_rigid = Y_ID(q, (qdot + qdot_r) / 2, qddot_r, with gravity)
              - Y_ID(q, (qdot - qdot_r) / 2, 0, no gravity),

where Y_ID theta = M qddot + c(q, qdot) (+ g) is inverse dynamics, the
first pass giving M qddot_r + c((qdot + qdot_r) / 2) + g and the second
c((qdot - qdot_r) / 2). The friction and rotor columns are ``diag(qdot_r)``
and ``diag(qddot_r)``. ``regressor_autodiff.AutoDiffArmRegressor``
computes the same matrix as a gradient of Drake's own AutoDiffXd dynamics;
it is the reference of the tests and the benchmark.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    ModelInstanceIndex,
    RigidBody,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import Context

from push_servo.control.newton_euler_regressor import (
    PARAMETERS_PER_BODY,
    NewtonEulerRegressor,
)

BODY_PARAMETER_NAMES = (
    "m",
    "mcx",
    "mcy",
    "mcz",
    "Ixx",
    "Iyy",
    "Izz",
    "Ixy",
    "Ixz",
    "Iyz",
)


def arm_joints(*, plant: MultibodyPlant, model_instance: ModelInstanceIndex):
    """Returns the single-dof joints of ``model_instance``, in velocity order.

    Raises ValueError for a joint with more than one dof (the friction and
    rotor columns assume one dof per joint).
    """
    joints = []
    for index in plant.GetJointIndices(model_instance):
        joint = plant.get_joint(index)
        if joint.num_velocities() == 0:
            continue
        if joint.num_velocities() != 1:
            raise ValueError(
                f"joint {joint.name()} has {joint.num_velocities()} dofs; "
                "the regressor supports single-dof joints only"
            )
        joints.append(joint)
    joints.sort(key=lambda j: j.velocity_start())
    return joints


def regressor_bodies(
    *, plant: MultibodyPlant, model_instance: ModelInstanceIndex
) -> list[RigidBody]:
    """Returns the bodies whose inertial parameters are columns of Y_r.

    These are all bodies moved by the joints of ``model_instance`` (in
    increasing ``BodyIndex``), including bodies of other model instances
    welded to the arm, such as a tool on the flange.
    """
    joint_indices = [
        j.index()
        for j in arm_joints(plant=plant, model_instance=model_instance)
    ]
    return [
        plant.get_body(b)
        for b in plant.GetBodiesKinematicallyAffectedBy(joint_indices)
    ]


def _joint_actuators(*, plant: MultibodyPlant, joints) -> list:
    """Returns, per joint, its actuator or None."""
    by_joint = {}
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        by_joint[actuator.joint().index()] = actuator
    return [by_joint.get(j.index()) for j in joints]


def _body_parameters(spatial_inertia) -> list[float]:
    """Returns [m, h (3), Ixx, Iyy, Izz, Ixy, Ixz, Iyz] of a SpatialInertia."""
    h = spatial_inertia.CalcComMoment()
    I_BBo_B = spatial_inertia.CalcRotationalInertia().CopyToFullMatrix3()
    return [
        spatial_inertia.get_mass(),
        h[0],
        h[1],
        h[2],
        I_BBo_B[0, 0],
        I_BBo_B[1, 1],
        I_BBo_B[2, 2],
        I_BBo_B[0, 1],
        I_BBo_B[0, 2],
        I_BBo_B[1, 2],
    ]


def true_parameters(
    *,
    plant: MultibodyPlant,
    context: Context,
    model_instance: ModelInstanceIndex,
    bodies: list[RigidBody] | None = None,
) -> np.ndarray:
    """Returns theta of ``model_instance`` as held in ``context``.

    Args:
        plant: a finalized ``MultibodyPlant`` (double).
        context: the plant's context (its parameters are read).
        model_instance: the arm.
        bodies: the bodies of theta; default ``regressor_bodies``.

    Returns:
        theta in the module's ordering (see the module docstring).
    """
    if bodies is None:
        bodies = regressor_bodies(plant=plant, model_instance=model_instance)
    joints = arm_joints(plant=plant, model_instance=model_instance)
    actuators = _joint_actuators(plant=plant, joints=joints)
    theta = []
    for body in bodies:
        theta += _body_parameters(body.CalcSpatialInertiaInBodyFrame(context))
    theta += [joint.GetDamping(context) for joint in joints]
    theta += [
        0.0 if a is None else a.calc_reflected_inertia(context)
        for a in actuators
    ]
    return np.asarray(theta, dtype=float)


def set_parameters(
    *,
    plant: MultibodyPlant,
    context: Context,
    model_instance: ModelInstanceIndex,
    theta: np.ndarray,
    bodies: list[RigidBody] | None = None,
) -> None:
    """Writes theta into ``context`` (inverse of ``true_parameters``).

    Raises if a body's parameters are not a physically valid spatial
    inertia. The reflected inertia is written as the rotor inertia
    ``I_r / gear_ratio**2`` (the gear ratio is kept).
    """
    if bodies is None:
        bodies = regressor_bodies(plant=plant, model_instance=model_instance)
    joints = arm_joints(plant=plant, model_instance=model_instance)
    actuators = _joint_actuators(plant=plant, joints=joints)
    theta = np.asarray(theta, dtype=float)
    _check_length(theta=theta, num_bodies=len(bodies), num_joints=len(joints))
    for k, body in enumerate(bodies):
        p = theta[PARAMETERS_PER_BODY * k : PARAMETERS_PER_BODY * (k + 1)]
        mass = p[0]
        G_BBo_B = UnitInertia(*(p[4:10] / mass))
        M_BBo_B = SpatialInertia(mass, p[1:4] / mass, G_BBo_B)
        body.SetSpatialInertiaInBodyFrame(context, M_BBo_B)
    n_b = PARAMETERS_PER_BODY * len(bodies)
    n = len(joints)
    for i, joint in enumerate(joints):
        joint.SetDamping(context, theta[n_b + i])
        actuator = actuators[i]
        reflected = theta[n_b + n + i]
        if actuator is None:
            if reflected != 0.0:
                raise ValueError(f"joint {joint.name()} has no actuator")
            continue
        rho = actuator.gear_ratio(context)
        if rho == 0.0:
            actuator.SetGearRatio(context, 1.0)
            rho = 1.0
        actuator.SetRotorInertia(context, reflected / rho**2)


def _check_length(*, theta, num_bodies, num_joints):
    expected = PARAMETERS_PER_BODY * num_bodies + 2 * num_joints
    if theta.shape != (expected,):
        raise ValueError(
            f"theta has shape {theta.shape}; expected ({expected},) for "
            f"{num_bodies} bodies and {num_joints} joints"
        )


def perturb_parameters(
    *,
    theta: np.ndarray,
    rng: np.random.Generator,
    error: float = 0.2,
    num_bodies: int | None = None,
) -> np.ndarray:
    """Returns nominal parameters off from ``theta`` by a relative ``error``.

    Each body is perturbed in physical coordinates so that the result stays
    a valid spatial inertia: mass ``m (1 +- error)``, centre-of-mass
    position ``c (1 +- error)`` per component, central rotational inertia
    ``I_cm (1 +- error)`` (a positive factor keeps it positive definite and
    the triangle inequalities), each sign drawn at random; the first moment
    and the inertia about the body origin are recomposed from these. Each
    friction coefficient and reflected inertia is scaled by ``1 +- error``.

    Args:
        theta: parameters in the module's ordering.
        rng: the random generator.
        error: relative error, in [0, 1).
        num_bodies: the number of bodies in theta; default
            ``len(theta) // 12`` (one body per joint, like a serial arm).
    """
    if not 0.0 <= error < 1.0:
        raise ValueError(f"error must be in [0, 1); got {error}")
    theta = np.asarray(theta, dtype=float)
    if num_bodies is None:
        if len(theta) % 12 != 0:
            raise ValueError("give num_bodies when bodies != joints")
        num_bodies = len(theta) // 12
    n_b = PARAMETERS_PER_BODY * num_bodies
    num_joints = (len(theta) - n_b) // 2
    _check_length(theta=theta, num_bodies=num_bodies, num_joints=num_joints)

    def factor(size=None):
        return 1.0 + error * rng.choice([-1.0, 1.0], size=size)

    out = theta.copy()
    for k in range(num_bodies):
        p = theta[PARAMETERS_PER_BODY * k : PARAMETERS_PER_BODY * (k + 1)]
        mass = p[0]
        if mass <= 0.0:
            continue
        c = p[1:4] / mass
        I_o = _inertia_matrix(p[4:10])
        I_cm = I_o - mass * (c @ c * np.eye(3) - np.outer(c, c))
        mass_new = mass * factor()
        c_new = c * factor(3)
        I_cm_new = I_cm * factor()
        I_o_new = I_cm_new + mass_new * (
            c_new @ c_new * np.eye(3) - np.outer(c_new, c_new)
        )
        out[PARAMETERS_PER_BODY * k : PARAMETERS_PER_BODY * (k + 1)] = [
            mass_new,
            *(mass_new * c_new),
            I_o_new[0, 0],
            I_o_new[1, 1],
            I_o_new[2, 2],
            I_o_new[0, 1],
            I_o_new[0, 2],
            I_o_new[1, 2],
        ]
    out[n_b:] = theta[n_b:] * factor(len(theta) - n_b)
    return out


def _inertia_matrix(p6) -> np.ndarray:
    """[Ixx, Iyy, Izz, Ixy, Ixz, Iyz] -> symmetric 3x3 matrix."""
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = p6
    return np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])


class ArmRegressor:
    """Evaluates Y_r(q, qdot, qdot_r, qddot_r) of P2 eq. (17).

    ``Y_r theta = M(q) qddot_r + C(q, qdot) qdot_r + g(q) + B qdot_r`` with
    the Christoffel C (see the module docstring), rows in the order of the
    model instance's velocities and columns in theta's ordering. The rigid
    columns come from ``NewtonEulerRegressor``.

    The plant is only used for its kinematics and gravity (its inertial
    parameters do not change Y_r). Arguments q, v of the methods are the
    model instance's positions and velocities.
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        model_instance: ModelInstanceIndex,
        bodies: list[RigidBody] | None = None,
    ):
        """
        Args:
            plant: a finalized ``MultibodyPlant`` (double); its chain is
                read once and it is not referenced afterwards.
            model_instance: the arm; its joints must be single-dof.
            bodies: the bodies of theta; default ``regressor_bodies``.

        Raises:
            ValueError: a joint other than the arm's revolute joints and
                welds moves one of the bodies.
        """
        if bodies is None:
            bodies = regressor_bodies(
                plant=plant, model_instance=model_instance
            )
        self._instance = model_instance
        joints = arm_joints(plant=plant, model_instance=model_instance)
        self._joint_names = [j.name() for j in joints]
        self._body_names = [b.name() for b in bodies]
        self._n = len(joints)
        if plant.num_positions(model_instance) != self._n:
            raise ValueError("the arm must have one position per velocity")
        self._num_rigid = PARAMETERS_PER_BODY * len(bodies)
        self._newton_euler = NewtonEulerRegressor(
            plant=plant, joints=joints, bodies=bodies
        )

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_parameters(self) -> int:
        return self._num_rigid + 2 * self._n

    @property
    def num_bodies(self) -> int:
        return len(self._body_names)

    def parameter_names(self) -> list[str]:
        """Names of theta's entries, e.g. ``iiwa_link_3/Ixy``."""
        names = [
            f"{body}/{p}"
            for body in self._body_names
            for p in BODY_PARAMETER_NAMES
        ]
        names += [f"{j}/b" for j in self._joint_names]
        names += [f"{j}/I_r" for j in self._joint_names]
        return names

    def _rigid_columns(self, *, q, v, v_r, vdot_r, out) -> None:
        """Writes the rigid columns of Y_r (n x 10 num_bodies) into out."""
        self._newton_euler.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r, out=out)

    def _calc_from_rigid_columns(self, *, q, v, v_r, vdot_r) -> np.ndarray:
        """Y_r of ``calc`` from ``_rigid_columns`` and the friction and
        rotor columns (for a subclass with other rigid columns)."""
        n, rigid = self._n, self._num_rigid
        Y = np.zeros((n, rigid + 2 * n))
        self._rigid_columns(q=q, v=v, v_r=v_r, vdot_r=vdot_r, out=Y[:, :rigid])
        rows = np.arange(n)
        Y[rows, rigid + rows] = v_r
        Y[rows, rigid + n + rows] = vdot_r
        return Y

    def calc(
        self,
        *,
        q: np.ndarray,
        v: np.ndarray,
        v_r: np.ndarray,
        vdot_r: np.ndarray,
    ) -> np.ndarray:
        """Returns Y_r(q, qdot=v, qdot_r=v_r, qddot_r=vdot_r), n x m."""
        return self._newton_euler.calc_with_joint_columns(
            q=q, v=v, v_r=v_r, vdot_r=vdot_r
        )
