"""Adaptive second-order sliding-mode visual torque controller (P2 sec. III).

One controller drives one arm so that a tool point T (fixed in a frame F of
the arm, the tool marker) follows a desired trajectory X_sd(t) in the 3-D
visual Cartesian space of the stereo rig (P2 sec. II), measured in pixels.

The maths is in ``adaptive_law`` (plain functions, P2 eq. 19-21 and
24-27, the gains ``AdaptiveGains``); this module is the ``LeafSystem``
that runs it.

When ``X_s_valid`` is 0 the arm holds still: the reference becomes
``qdot_r = -K_hold (q - q_hold)`` with q_hold latched when the feature was
lost (so ``qdot_r = 0`` at that instant; ``K_hold = 0`` gives the pure
``qdot_r = 0`` hold) and ``qddot_r = -K_hold qdot``, giving gravity
compensation plus damping from the same law (26). The sliding integrals are
frozen; the adaptation law (27) keeps running (``adapt_while_holding``),
which with this reference is the Slotine-Li adaptive regulator and pulls q
back to q_hold despite the model error. When the feature comes back the
sliding terms restart with ``t0`` = now and ``S_sd(t0) = S_s(t0)``, which
makes ``S_sdelta(t0) = 0`` and the reference continuous (P2 sec. III-E.2).

The controller sees only its inputs and its own nominal plant (kinematics
and the structure of Y_r; the inertial parameters it uses are theta_hat,
initialised from the nominal model), never the simulated plant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    Frame,
    JacobianWrtVariable,
    ModelInstanceIndex,
)
from pydrake.systems.framework import Context, LeafSystem

from push_servo.control.adaptive_law import (
    AdaptiveGains,
    floor_limited_task,
    gain_vector,
    limited_norm,
    redundant_joint_reference,
    visual_sliding_reference,
    visual_state_estimate,
)
from push_servo.control.regressor import (
    ArmRegressor,
    arm_joints,
    true_parameters,
)
from push_servo.control.tracking_state import TrackingState


class AdaptiveVisualTorqueController(LeafSystem):
    """Adaptive image-based second-order sliding-mode torque control.

    Implements P2 eq. (19)-(21) and (24)-(27) (see the module docstring),
    discrete with a configurable period, for one arm of a nominal plant.

    .. pydrake_system::

        name: AdaptiveVisualTorqueController
        input_ports:
        - arm_state
        - X_s
        - X_s_valid
        - X_sd
        - Xdot_sd
        - J_img
        - z_des_W (optional)
        output_ports:
        - tau

    Inputs: ``arm_state`` (q, qdot; 2n), ``X_s`` (3, measured visual
    position of the tool point [px]), ``X_s_valid`` (1, > 0.5 when X_s is
    valid), ``X_sd`` (3, desired visual position [px]), ``Xdot_sd`` (3,
    desired visual velocity [px/s]), ``J_img`` (9, the 3 x 3 image Jacobian
    estimate, row-major [px/m], mapping world-frame tool velocity to visual
    velocity, P2 eq. 12), ``z_des_W`` (3, optional: the direction the
    null space holds the tool axis in, world; unconnected, the
    constructor's ``z_des_W``). Output: ``tau`` (n, joint torques in the
    order of the model instance's actuation input port, saturated to the
    effort limits), held between ticks.

    With ``gains.floor_height`` the tool point's velocity asked of the
    joint reference never takes it below that height over the arm's base
    plane (``adaptive_law.floor_limited_task``: the arm's own forward
    kinematics, not the camera; ours, not P2's).

    Discrete state groups: 0 is theta_hat (``get_theta_hat``), 1 holds the
    sliding integrals and the other tracking memory (``TrackingState``,
    ``get_tracking``), 2 is the torque being applied. An initialization
    event computes the hold torque from the inputs at the start, so tau is
    meaningful from t = 0.
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        model_instance: ModelInstanceIndex,
        frame_F: Frame | None = None,
        p_FT: Sequence[float] = (0.0, 0.0, 0.225),
        gains: AdaptiveGains | None = None,
        period: float = 0.002,
        theta_hat_initial: np.ndarray | None = None,
        q_nominal: Sequence[float] | None = None,
        z_des_W: Sequence[float] = (0.0, 0.0, -1.0),
    ):
        """
        Args:
            plant: the controller's own nominal plant (finalized, double),
                never the simulated one; only its kinematics are used.
            model_instance: the arm in ``plant``; fully actuated,
                single-dof joints.
            frame_F: frame carrying the tool point; default the arm's
                ``iiwa_flange``.
            p_FT: the tool point (marker) in F [m].
            gains: default ``AdaptiveGains()``.
            period: control period [s] (P2 asks for a fast torque loop;
                0.002 s is 500 Hz).
            theta_hat_initial: initial theta_hat; default the nominal
                plant's parameters (``true_parameters`` of its default
                context).
            q_nominal: posture for the null-space term; default the arm's
                posture at initialization.
            z_des_W: desired direction of F's z axis in world.
        """
        super().__init__()
        self.set_name("adaptive_visual_torque_controller")
        if period <= 0.0:
            raise ValueError("period must be positive")
        self._plant = plant
        self._instance = model_instance
        self._context = plant.CreateDefaultContext()
        self._frame_F = (
            frame_F
            if frame_F is not None
            else plant.GetFrameByName("iiwa_flange", model_instance)
        )
        self._p_FT = np.asarray(p_FT, dtype=float).reshape(3)
        self._z_des_W = np.asarray(z_des_W, dtype=float).reshape(3)
        self._z_des_W /= np.linalg.norm(self._z_des_W)
        self._gains = gains if gains is not None else AdaptiveGains()
        self._period = float(period)
        self._regressor = ArmRegressor(
            plant=plant, model_instance=model_instance
        )
        n = self._regressor.num_joints
        m = self._regressor.num_parameters
        self._n = n
        self._m = m

        # Velocity columns of this arm in the full plant's v.
        joints = arm_joints(plant=plant, model_instance=model_instance)
        self._v_indices = np.array([j.velocity_start() for j in joints])
        # None when the arm's columns are all of the plant's, in order.
        self._v_columns = (
            None
            if np.array_equal(
                self._v_indices, np.arange(plant.num_velocities())
            )
            else self._v_indices
        )
        self._q_key = None  # q of the positions in self._context
        self._J_img_key = None  # J_img of self._J_img_inv
        self._J_img_inv = None
        column = {int(j.index()): i for i, j in enumerate(joints)}

        # Actuators in the order of the instance's actuation input port.
        actuator_indices = sorted(
            plant.GetJointActuatorIndices(model_instance), key=int
        )
        if len(actuator_indices) != n:
            raise ValueError("the arm must be fully actuated")
        self._u_to_v = np.empty(n, dtype=int)
        self._effort_limit = np.empty(n)
        for i, index in enumerate(actuator_indices):
            actuator = plant.get_joint_actuator(index)
            self._u_to_v[i] = column[int(actuator.joint().index())]
            self._effort_limit[i] = actuator.effort_limit()
        if sorted(self._u_to_v) != list(range(n)):
            raise ValueError("each joint needs exactly one actuator")
        # Effort limits in velocity order.
        self._tau_limit_v = np.empty(n)
        self._tau_limit_v[self._u_to_v] = self._effort_limit

        g = self._gains
        self._K_d = gain_vector(value=g.K_d, size=n, name="K_d")
        self._Gamma = gain_vector(value=g.Gamma, size=m, name="Gamma")
        # Constant factors of eq. (26)-(27), formed once: -K_d and
        # period * Gamma are the products the expressions formed per tick.
        self._minus_K_d = -self._K_d
        self._h_Gamma = self._period * self._Gamma
        self._minus_tau_limit_v = -self._tau_limit_v

        if theta_hat_initial is None:
            theta_hat_initial = true_parameters(
                plant=plant,
                context=self._context,
                model_instance=model_instance,
            )
        theta_hat_initial = np.asarray(theta_hat_initial, dtype=float)
        if theta_hat_initial.shape != (m,):
            raise ValueError(f"theta_hat_initial must have {m} entries")

        self._slices = TrackingState.layout(num_joints=n)
        tracking0 = TrackingState(
            np.zeros(max(s.stop for s in self._slices.values())),
            slices=self._slices,
        )
        if q_nominal is not None:
            tracking0.q_nominal = np.asarray(q_nominal)
            tracking0.q_nominal_set = True

        self._theta_index = self.DeclareDiscreteState(theta_hat_initial)
        self._tracking_index = self.DeclareDiscreteState(tracking0.vector)
        self._tau_index = self.DeclareDiscreteState(n)

        self._arm_state = self.DeclareVectorInputPort("arm_state", 2 * n)
        self._X_s = self.DeclareVectorInputPort("X_s", 3)
        self._X_s_valid = self.DeclareVectorInputPort("X_s_valid", 1)
        self._X_sd = self.DeclareVectorInputPort("X_sd", 3)
        self._Xdot_sd = self.DeclareVectorInputPort("Xdot_sd", 3)
        self._J_img = self.DeclareVectorInputPort("J_img", 9)
        self._z_des_in = self.DeclareVectorInputPort("z_des_W", 3)
        self.DeclareStateOutputPort("tau", self._tau_index)

        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=0.0, update=self._update
        )
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self._load_kernels(theta_hat=theta_hat_initial)

    def _load_kernels(self, *, theta_hat: np.ndarray) -> None:
        """Runs the law once at the plant's default posture, so that the
        compiled kernels (``newton_euler_kernel``, ``adaptive_law_kernel``)
        are loaded from Numba's cache, or compiled, here at build (0.3-0.8
        s once per process) and not inside the first simulated ticks."""
        q = self._plant.GetPositions(self._context, self._instance)
        zero = np.zeros(self._n)
        self._torque(
            q=q, v=zero, qdot_r=zero, qddot_r=zero, theta_hat=theta_hat
        )
        J, J_w, R_WF, _ = self._kinematics(q)
        redundant_joint_reference(
            J=J,
            J_w=J_w,
            R_WF=R_WF,
            q=q,
            q_nominal=q,
            v_task=np.zeros(3),
            gains=self._gains,
            z_des_W=self._z_des_W,
        )

    # -- accessors ---------------------------------------------------------

    @property
    def regressor(self) -> ArmRegressor:
        return self._regressor

    @property
    def period(self) -> float:
        return self._period

    @property
    def gains(self) -> AdaptiveGains:
        return self._gains

    def effort_limits(self) -> np.ndarray:
        """Effort limits in the order of ``tau``."""
        return self._effort_limit.copy()

    def get_theta_hat(self, context: Context) -> np.ndarray:
        """theta_hat held in ``context``."""
        return context.get_discrete_state(self._theta_index).CopyToVector()

    def get_tracking(self, context: Context) -> dict[str, np.ndarray]:
        """The tracking memory (sliding integrals, X_hat, ...) by name."""
        x = context.get_discrete_state(self._tracking_index).CopyToVector()
        return {name: x[s] for name, s in self._slices.items()}

    def theta_state_index(self) -> int:
        return self._theta_index

    def tracking_state_index(self) -> int:
        return self._tracking_index

    def tau_state_index(self) -> int:
        return self._tau_index

    # -- kinematics --------------------------------------------------------

    def _kinematics(self, q):
        """(J, J_w, R_WF, p_WT) at q: the translational Jacobian of T and
        the angular one of F (this arm's columns), from one spatial
        Jacobian (the same numbers as the two separate queries), F's
        orientation and T's position. The positions are set only when q
        changed."""
        plant = self._plant
        context = self._context
        key = q.tobytes()
        if key != self._q_key:
            plant.SetPositions(context, self._instance, q)
            self._q_key = key
        W = plant.world_frame()
        J_V = plant.CalcJacobianSpatialVelocity(
            context,
            JacobianWrtVariable.kV,
            self._frame_F,
            self._p_FT,
            W,
            W,
        )
        if self._v_columns is not None:
            J_V = J_V[:, self._v_columns]
        X_WF = self._frame_F.CalcPoseInWorld(context)
        return J_V[3:], J_V[:3], X_WF.rotation().matrix(), X_WF @ self._p_FT

    def _J_img_inverse(self, J_img):
        """J_img^-1, kept while J_img is unchanged (it changes with the
        camera frames, 25 Hz, not at every tick)."""
        key = J_img.tobytes()
        if key != self._J_img_key:
            self._J_img_inv = np.linalg.inv(J_img)
            self._J_img_key = key
        return self._J_img_inv

    # -- events ------------------------------------------------------------

    def _axis(self, context) -> np.ndarray:
        """The tool axis to hold: the ``z_des_W`` input if connected (made
        a unit vector), else the constructor's."""
        if not self._z_des_in.HasValue(context):
            return self._z_des_W
        z = self._z_des_in.Eval(context)
        return z / math.sqrt(z.dot(z))

    def _initialize(self, context, discrete_state):
        x = self._arm_state.Eval(context)
        q = x[: self._n]
        v = x[self._n :]
        tracking = discrete_state.get_mutable_vector(self._tracking_index)
        s = TrackingState(tracking.CopyToVector(), slices=self._slices)
        s.q_hold = q
        s.hold_set = True
        s.active = False
        s.have_prev = False
        if not s.q_nominal_set:
            s.q_nominal = q
            s.q_nominal_set = True
        tracking.SetFromVector(s.vector)
        theta_hat = context.get_discrete_state(self._theta_index).CopyToVector()
        tau_v = self._torque(
            q=q,
            v=v,
            qdot_r=np.zeros(self._n),
            qddot_r=-self._gains.K_hold * v,
            theta_hat=theta_hat,
        )[0]
        discrete_state.get_mutable_vector(self._tau_index).SetFromVector(
            tau_v[self._u_to_v]
        )

    def _torque(self, *, q, v, qdot_r, qddot_r, theta_hat):
        """P2 eq. (25)-(26) with saturation; returns (tau_v, Y_r, S_q)."""
        Y = self._regressor.calc(q=q, v=v, v_r=qdot_r, vdot_r=qddot_r)
        S_q = v - qdot_r
        tau = self._minus_K_d * S_q + Y @ theta_hat
        # np.clip's result, without its per-call cost.
        tau = np.minimum(
            np.maximum(tau, self._minus_tau_limit_v), self._tau_limit_v
        )
        return tau, Y, S_q

    def _update(self, context, discrete_state):
        n = self._n
        g = self._gains
        h = self._period
        x = self._arm_state.Eval(context)
        q = x[:n]
        v = x[n:]
        valid = self._X_s_valid.Eval(context)[0] > 0.5
        # A view of the context's theta_hat; read, never written.
        xd = context.get_discrete_state()
        theta_hat = xd.value(self._theta_index)
        s = TrackingState(
            np.array(xd.value(self._tracking_index)), slices=self._slices
        )
        if not s.q_nominal_set:
            s.q_nominal = q
            s.q_nominal_set = True

        if valid:
            X_s = self._X_s.Eval(context)
            X_sd = self._X_sd.Eval(context)
            Xdot_sd = self._Xdot_sd.Eval(context)
            J_img = self._J_img.Eval(context).reshape(3, 3)
            J, J_w, R_WF, p_WT = self._kinematics(q)
            J_s = J_img @ J  # P2 eq. (13)
            J_s_qdot = J_s @ v
            t = context.get_time()
            active = s.active
            if not active:
                X_hat, bias = X_s, np.zeros(3)
                s.t_frame = t
            else:
                new_frame = X_s.tolist() != s.X_last.tolist()
                X_hat, bias = visual_state_estimate(
                    X_s=X_s,
                    new_frame=new_frame,
                    X_hat=s.X_hat,
                    bias=s.Xdot_bias,
                    J_s_qdot=J_s_qdot,
                    frame_interval=t - s.t_frame,
                    period=h,
                    rate=g.visual_velocity_bias_rate,
                    jump=g.visual_jump_px,
                )
                if new_frame:
                    s.t_frame = t
            s.X_last = X_s
            s.X_hat = X_hat
            s.Xdot_bias = bias
            Xdot_s = J_s_qdot + bias
            dX = X_hat - X_sd
            dXdot = Xdot_s - Xdot_sd
            if not active:
                s.t0 = t
                s.S_s0 = dXdot + g.K_p * dX
                s.int_S = 0.0
                s.int_tanh = 0.0
                s.active = True
                s.hold_set = False
                s.have_prev = False
            Xdot_sr, _, int_S, int_tanh = visual_sliding_reference(
                dX=dX,
                dXdot=dXdot,
                Xdot_sd=Xdot_sd,
                S_s0=s.S_s0,
                elapsed=t - s.t0,
                int_S=s.int_S,
                int_tanh=s.int_tanh,
                period=h,
                gains=g,
            )
            s.int_S = int_S
            s.int_tanh = int_tanh
            # P2 eq. (19), (24): qdot_r = J_s^-1 Xdot_sr with J_s^-1 =
            # J^# J_img^-1, plus the redundancy terms.
            qdot_r = redundant_joint_reference(
                J=J,
                J_w=J_w,
                R_WF=R_WF,
                q=q,
                q_nominal=s.q_nominal,
                v_task=floor_limited_task(
                    v_task=limited_norm(
                        self._J_img_inverse(J_img) @ Xdot_sr, g.max_task_speed
                    ),
                    height=float(p_WT[2]),
                    floor=g.floor_height,
                    rate=g.K_p,
                ),
                gains=g,
                z_des_W=self._axis(context),
            )
            if s.have_prev:
                qddot_r = (qdot_r - s.qdot_r_prev) / h
            else:
                qddot_r = np.zeros(n)
            s.qdot_r_prev = qdot_r
            s.have_prev = True
            tau_v, Y, S_q = self._torque(
                q=q, v=v, qdot_r=qdot_r, qddot_r=qddot_r, theta_hat=theta_hat
            )
            # P2 eq. (27), forward Euler.
            theta_hat = theta_hat - self._h_Gamma * (Y.T @ S_q)
        else:
            if not s.hold_set:
                s.q_hold = q  # latch where the feature was lost
                s.hold_set = True
            s.active = False
            s.have_prev = False
            qdot_r = -g.K_hold * (q - s.q_hold)
            qddot_r = -g.K_hold * v
            tau_v, Y, S_q = self._torque(
                q=q, v=v, qdot_r=qdot_r, qddot_r=qddot_r, theta_hat=theta_hat
            )
            if g.adapt_while_holding:
                theta_hat = theta_hat - self._h_Gamma * (Y.T @ S_q)

        discrete_state.set_value(self._theta_index, theta_hat)
        discrete_state.set_value(self._tracking_index, s.vector)
        discrete_state.set_value(self._tau_index, tau_v[self._u_to_v])
