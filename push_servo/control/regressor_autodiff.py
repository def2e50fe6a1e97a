"""The regressor Y_r of P2 eq. (17) from Drake's AutoDiffXd dynamics.

The reference for ``ArmRegressor`` (whose rigid columns come from the
NumPy Newton-Euler recursion): the tests and ``benchmarks/
bench_controller.py`` compare the two. Nothing in the controllers uses it.

The linear dependence on theta is exact, so Y_r is the gradient of the
generalized forces with respect to theta, whatever value theta has. The
reference keeps a ``MultibodyPlant_[AutoDiffXd]`` (``ToAutoDiffXd``) whose
bodies' spatial inertias are set once, in its context, from parameters
carrying unit derivatives. One evaluation is then

    Y_rigid = d/dtheta [ ID(q, (qdot + qdot_r) / 2, qddot_r)
                         - c(q, (qdot - qdot_r) / 2) - tau_g(q) ]

with Drake's ``CalcInverseDynamics`` (ID = M a + c(v), with gravity, and
any other force element, entered as an applied force) and
``CalcBiasTerm``. Terms that do not depend on theta (e.g. the plant's own
reflected inertia inside ID) have no derivatives and drop out. Other model
instances stay at their default state with zero velocity.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    ModelInstanceIndex,
    MultibodyForces_,
    RigidBody,
    SpatialInertia_,
    UnitInertia_,
)

from push_servo.control.regressor import (
    PARAMETERS_PER_BODY,
    ArmRegressor,
    _body_parameters,
    arm_joints,
    regressor_bodies,
)


def _to_autodiff(x: np.ndarray) -> np.ndarray:
    """Float vector -> AutoDiffXd vector without derivatives."""
    return np.array([AutoDiffXd(float(xi)) for xi in x], dtype=object)


class AutoDiffArmRegressor(ArmRegressor):
    """``ArmRegressor`` with its rigid columns from AutoDiffXd gradients of
    Drake's inverse dynamics and bias term (module docstring)."""

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        model_instance: ModelInstanceIndex,
        bodies: list[RigidBody] | None = None,
    ):
        """Arguments as ``ArmRegressor``; the plant is copied to
        AutoDiffXd and not referenced afterwards."""
        if bodies is None:
            bodies = regressor_bodies(
                plant=plant, model_instance=model_instance
            )
        super().__init__(
            plant=plant, model_instance=model_instance, bodies=bodies
        )
        joints = arm_joints(plant=plant, model_instance=model_instance)
        self._v_indices = np.array(
            [j.velocity_start() for j in joints], dtype=int
        )
        self._ad_plant = plant.ToAutoDiffXd()
        self._ad_context = self._ad_plant.CreateDefaultContext()
        double_context = plant.CreateDefaultContext()
        num_derivatives = self._num_rigid
        for k, body in enumerate(bodies):
            values = _body_parameters(
                body.CalcSpatialInertiaInBodyFrame(double_context)
            )
            if values[0] <= 0.0:
                # A massless body: any valid value works, the result is
                # the same (linearity); use a unit point mass at Bo.
                values = [1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
            ad = []
            for i, value in enumerate(values):
                derivatives = np.zeros(num_derivatives)
                derivatives[PARAMETERS_PER_BODY * k + i] = 1.0
                ad.append(AutoDiffXd(value, derivatives))
            mass = ad[0]
            p_BoBcm_B = np.array([h / mass for h in ad[1:4]], dtype=object)
            G_BBo_B = UnitInertia_[AutoDiffXd](*[i / mass for i in ad[4:10]])
            M_BBo_B = SpatialInertia_[AutoDiffXd](
                mass, p_BoBcm_B, G_BBo_B, skip_validity_check=True
            )
            self._ad_plant.get_body(body.index()).SetSpatialInertiaInBodyFrame(
                self._ad_context, M_BBo_B
            )
        self._forces = MultibodyForces_[AutoDiffXd](self._ad_plant)
        self._nv = self._ad_plant.num_velocities()

    def _gradient(self, tau) -> np.ndarray:
        grad = ExtractGradient(tau)
        if grad.shape[1] == 0:  # no entry depends on theta
            return np.zeros((self._n, self._num_rigid))
        return grad[self._v_indices]

    def _full_v(self, v_instance):
        v = np.zeros(self._nv)
        v[self._v_indices] = v_instance
        return v

    def calc(
        self,
        *,
        q: np.ndarray,
        v: np.ndarray,
        v_r: np.ndarray,
        vdot_r: np.ndarray,
    ) -> np.ndarray:
        """Returns Y_r(q, qdot=v, qdot_r=v_r, qddot_r=vdot_r), n x m, its
        rigid columns from Drake's AutoDiffXd dynamics."""
        return self._calc_from_rigid_columns(q=q, v=v, v_r=v_r, vdot_r=vdot_r)

    def _rigid_columns(self, *, q, v, v_r, vdot_r, out) -> None:
        plant = self._ad_plant
        context = self._ad_context
        v = np.asarray(v, dtype=float)
        v_r = np.asarray(v_r, dtype=float)
        plant.SetPositions(context, self._instance, _to_autodiff(q))
        plant.SetVelocities(
            context, self._instance, _to_autodiff(0.5 * (v + v_r))
        )
        # One pass gives M vdot_r + c((v + v_r) / 2) - tau_g: gravity (and
        # any other force element, whose parameter-free part drops out of
        # the gradient) enters as an applied force of inverse dynamics.
        forces = self._forces
        forces.SetZero()
        plant.CalcForceElementsContribution(context, forces)
        tau_id = plant.CalcInverseDynamics(
            context, _to_autodiff(self._full_v(vdot_r)), forces
        )
        plant.SetVelocities(
            context, self._instance, _to_autodiff(0.5 * (v - v_r))
        )
        c_minus = plant.CalcBiasTerm(context)
        out[:] = self._gradient(tau_id) - self._gradient(c_minus)
