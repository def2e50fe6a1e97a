"""Adaptive second-order sliding-mode visual torque controller (P2 sec. III).

One controller drives one arm so that a tool point T (fixed in a frame F of
the arm, the tool marker) follows a desired trajectory X_sd(t) in the 3-D
visual Cartesian space of the stereo rig (P2 sec. II), measured in pixels.

The maths (plain functions below, the ``LeafSystem`` after them):

- visual errors, P2 eq. (21): ``dX = X_s - X_sd``, ``dXdot = Xdot_s -
  Xdot_sd`` with ``Xdot_s = J_s qdot + bias`` (the visual Jacobian times
  the measured joint velocity, so no image differencing; see below),
  ``S_s = dXdot + K_p dX``, ``S_sd = S_s(t0) exp(-k (t - t0))``,
  ``S_sdelta = S_s - S_sd``;
- nominal visual reference, P2 eq. (20), with ``tanh(mu .)`` in place of
  ``sign(.)`` as P2 sec. III advises: ``Xdot_sr = Xdot_sd - K_p dX + S_sd -
  K_1 int S_sdelta - K_2 int tanh(mu S_sdelta)``;
- joint reference, P2 eq. (19) and (24): ``qdot_r = J_s^-1 Xdot_sr`` with
  ``J_s = J_img J(q)``; J(q) (3 x 7) is the translational Jacobian of T
  from the controller's nominal kinematics. The arm is redundant, so
  ``J_s^-1`` is ``J^# J_img^-1`` with J^# a damped pseudo-inverse of J
  (damping only near a singularity, so ``J_s qdot_r = Xdot_sr`` holds
  exactly elsewhere, as the proof needs). The redundancy (7 joints, a 3-D
  task) is resolved by task priority inside the null space of J: second,
  the tool axis z_F is turned toward ``z_des = -z_W`` (vertical, pointing
  down); third, the posture is pulled toward a nominal one (which sets the
  elbow); see ``redundant_joint_reference``;
- ``qddot_r`` by backward differencing of qdot_r over one period (every
  term of qdot_r is a smooth function of the state and of the integrals,
  so the difference is the derivative to first order; the first tick after
  (re)starting uses 0);
- joint error surface, P2 eq. (25): ``S_q = qdot - qdot_r``;
- torque, P2 eq. (26): ``tau = -K_d S_q + Y_r theta_hat``, saturated to the
  actuators' effort limits; adaptation, P2 eq. (27): ``theta_hat_dot =
  -Gamma Y_r^T S_q`` (forward Euler over the period). Y_r is
  ``push_servo.control.regressor.ArmRegressor`` (P2 eq. 17, Christoffel C).

Between camera frames (25 Hz against the >= 500 Hz torque loop) X_s is
predicted as ``X_hat += period * Xdot_s`` from the last measurement, with
``Xdot_s = J_s qdot + bias``; the bias, learnt from the prediction error at
each frame, removes the velocity error that a wrong J_img estimate would
otherwise turn into a steady position error of about ``(J_img - J_img_true)
pdot / K_p`` (see ``visual_state_estimate``). A frame is recognised as new
when the ``X_s`` input changes.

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

import dataclasses
from collections.abc import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    Frame,
    JacobianWrtVariable,
    ModelInstanceIndex,
)
from pydrake.systems.framework import Context, LeafSystem

from push_servo.control.regressor import (
    ArmRegressor,
    arm_joints,
    true_parameters,
)

Z_DOWN_W = np.array([0.0, 0.0, -1.0])


@dataclasses.dataclass
class AdaptiveGains:
    """Gains of P2 eq. (20)-(21), (26)-(27) and of the redundancy terms.

    Scalars are diagonal gains; ``K_d`` and ``Gamma`` also accept one value
    per joint / per parameter. Visual quantities are in pixels, so K_2 and
    mu depend on the scale of J_img (the defaults suit about 1000 px/m).
    """

    K_p: float = 5.0
    """Visual position error gain [1/s], eq. (20)-(21)."""
    K_1: float = 5.0
    """Gain on the integral of S_sdelta [1/s], eq. (20)."""
    K_2: float = 20.0
    """Gain on the integral of tanh(mu S_sdelta) [px/s^2], eq. (20)."""
    k: float = 10.0
    """Decay rate of S_sd [1/s], eq. (21)."""
    mu: float = 0.1
    """Slope of tanh, replacing sign [s/px]."""
    K_d: float | Sequence[float] = (100.0, 100.0, 60.0, 60.0, 30.0, 15.0, 15.0)
    """Joint error-surface gain [N m s/rad], eq. (26); the default is per
    joint of the 7-joint iiwa14 (give a scalar or n values for other arms)."""
    Gamma: float | Sequence[float] = 0.2
    """Adaptation gain, eq. (27)."""
    K_axis: float = 5.0
    """Null-space gain holding the tool axis along z_des [1/s]."""
    K_posture: float = 1.0
    """Null-space gain toward the nominal posture [1/s]."""
    K_hold: float = 5.0
    """Position gain of the hold-still reference [1/s] (0: qdot_r = 0)."""
    adapt_while_holding: bool = True
    """Keep the adaptation law (27) running while holding still (the
    Slotine-Li regulator then pulls q back to q_hold despite the model
    error); the sliding integrals are frozen either way."""
    visual_velocity_bias_rate: float = 7.5
    """Bandwidth of the visual velocity bias estimate [1/s] (0: off; 7.5 is
    a gain of 0.3 per 25 Hz frame); see ``visual_state_estimate``."""
    visual_jump_px: float = 10.0
    """A frame whose prediction error exceeds this [px] is a discontinuity
    (the head moved): it resets the estimate, not the velocity bias."""
    max_task_speed: float = 0.5
    """Largest tool speed asked of the joint reference [m/s]: J_img^-1 of
    the 3-D visual space grows without bound near the virtual cameras'
    singular plane (P2 Remark 1), and an arm must not fly off there."""
    singular_value_threshold: float = 0.05
    """Smallest singular value of J [m/rad] below which J^# is damped."""
    max_damping: float = 0.05
    """Damping of J^# [m/rad] at a singularity."""


def visual_state_estimate(
    *,
    X_s: np.ndarray,
    new_frame: bool,
    X_hat: np.ndarray,
    bias: np.ndarray,
    J_s_qdot: np.ndarray,
    frame_interval: float,
    period: float,
    rate: float,
    jump: float = np.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """One tick of the visual position / velocity estimate between frames.

    The visual velocity is ``Xdot_s = J_s qdot + bias`` and the position is
    predicted with it, ``X_hat += period * Xdot_s`` (the P2 design note:
    predict with J_s qdot between 25 Hz frames). On a new frame the
    position is reset to the measurement and the prediction error over the
    frame interval corrects the bias, ``bias += beta * (X_s - X_pred) /
    frame_interval`` with ``beta = min(1, rate * frame_interval)``, so the
    bias converges at ``rate`` whatever the frame rate. The bias absorbs
    the error of the J_img estimate in the velocity (J_img is only an
    estimate, P2 sec. III-C), so that the visual velocity error of eq. (21)
    is not biased by it. A frame whose prediction error exceeds ``jump``
    pixels is a discontinuity of the measurement, not a velocity error (the
    stereo head has moved, or a feature was re-acquired): the position is
    reset to it and the bias is left as it was.

    Args:
        X_s: the measurement input [px].
        new_frame: whether X_s is a new frame.
        X_hat: the estimate at the previous tick [px].
        bias: the velocity bias estimate [px/s].
        J_s_qdot: ``J_img J(q) qdot`` [px/s].
        frame_interval: time since the previous frame [s].
        period: the controller period [s].
        rate: the bandwidth of the bias estimate [1/s] (0: no bias).
        jump: prediction error [px] above which a frame is a jump.

    Returns:
        (X_hat, bias) at this tick.
    """
    X_pred = X_hat + period * (J_s_qdot + bias)
    if not new_frame:
        return X_pred, bias
    innovation = np.asarray(X_s, dtype=float) - X_pred
    if (
        frame_interval > 0.0
        and rate > 0.0
        and np.max(np.abs(innovation)) <= jump
    ):
        beta = min(1.0, rate * frame_interval)
        bias = bias + beta * (X_s - X_pred) / frame_interval
    return np.array(X_s, dtype=float), bias


def damped_pseudo_inverse(
    *, J: np.ndarray, threshold: float, max_damping: float
) -> tuple[np.ndarray, np.ndarray]:
    """Returns (J^#, null-space projector) of a wide Jacobian J.

    ``J^# = V diag(s / (s^2 + lambda^2)) U^T`` with ``lambda^2 =
    max_damping^2 (1 - (s_min / threshold)^2)`` when ``s_min < threshold``
    and 0 otherwise, so J^# is the exact pseudo-inverse away from
    singularities; the projector is ``I - J^# J``.
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    s_min = s[-1]
    lam2 = 0.0
    if s_min < threshold:
        lam2 = max_damping**2 * (1.0 - (s_min / threshold) ** 2)
    J_pinv = (Vt.T * (s / (s**2 + lam2))) @ U.T
    N = np.eye(J.shape[1]) - J_pinv @ J
    return J_pinv, N


def visual_sliding_reference(
    *,
    dX: np.ndarray,
    dXdot: np.ndarray,
    Xdot_sd: np.ndarray,
    S_s0: np.ndarray,
    elapsed: float,
    int_S: np.ndarray,
    int_tanh: np.ndarray,
    period: float,
    gains: AdaptiveGains,
):
    """One tick of P2 eq. (20)-(21) with tanh in place of sign.

    Args:
        dX, dXdot: visual position and velocity errors [px, px/s].
        Xdot_sd: desired visual velocity [px/s].
        S_s0: S_s at the start time t0.
        elapsed: t - t0 [s].
        int_S, int_tanh: the integrals of S_sdelta and tanh(mu S_sdelta) up
            to the previous tick.
        period: the integration step [s].
        gains: the gains.

    Returns:
        (Xdot_sr, S_sdelta, int_S, int_tanh) with the integrals advanced by
        one step (backward rectangle rule, including this tick).
    """
    S_s = dXdot + gains.K_p * dX
    S_sd = S_s0 * np.exp(-gains.k * elapsed)
    S_sdelta = S_s - S_sd
    int_S = int_S + period * S_sdelta
    int_tanh = int_tanh + period * np.tanh(gains.mu * S_sdelta)
    Xdot_sr = (
        Xdot_sd
        - gains.K_p * dX
        + S_sd
        - gains.K_1 * int_S
        - gains.K_2 * int_tanh
    )
    return Xdot_sr, S_sdelta, int_S, int_tanh


def redundant_joint_reference(
    *,
    J: np.ndarray,
    J_w: np.ndarray,
    R_WF: np.ndarray,
    q: np.ndarray,
    q_nominal: np.ndarray,
    v_task: np.ndarray,
    gains: AdaptiveGains,
    z_des_W: np.ndarray = Z_DOWN_W,
) -> np.ndarray:
    """Returns qdot_r for a redundant arm: the tool point task first, the
    tool axis second, the posture third (task-priority resolution).

    ``qdot_r = J^# v_task + (J_a N)^# (w_a - J_a J^# v_task) + N_2 z`` with
    N = I - J^# J, the axis task ``J_a = [x_F, y_F]^T J_w`` (the angular
    velocity components that tilt F's z axis), its command ``w_a = [x_F,
    y_F]^T K_axis (z_F x z_des)`` (z_F turns toward z_des at rate K_axis),
    ``N_2 = N - (J_a N)^# (J_a N)`` and ``z = K_posture (q_nominal - q)``.
    ``J qdot_r = v_task`` holds exactly away from singularities, so the
    redundancy never disturbs the visual task (P2 eq. 19, 24).

    Args:
        J: translational Jacobian of the tool point (3 x n) [m/rad].
        J_w: angular velocity Jacobian of frame F (3 x n).
        R_WF: orientation of F in world.
        q: joint positions; q_nominal: the posture to stay near.
        v_task: the tool point velocity to realise, J_img^-1 Xdot_sr [m/s].
        gains: the gains (K_axis, K_posture, pseudo-inverse damping).
        z_des_W: the desired direction of F's z axis in world.
    """
    J_pinv, N = damped_pseudo_inverse(
        J=J,
        threshold=gains.singular_value_threshold,
        max_damping=gains.max_damping,
    )
    qdot_1 = J_pinv @ v_task
    xy_F = R_WF[:, :2].T
    J_a = xy_F @ J_w
    w_a = xy_F @ (gains.K_axis * np.cross(R_WF[:, 2], z_des_W))
    J_aN = J_a @ N
    J_aN_pinv, _ = damped_pseudo_inverse(
        J=J_aN,
        threshold=gains.singular_value_threshold,
        max_damping=gains.max_damping,
    )
    qdot_2 = J_aN_pinv @ (w_a - J_a @ qdot_1)
    N_2 = N - J_aN_pinv @ J_aN
    qdot_3 = N_2 @ (gains.K_posture * (q_nominal - q))
    return qdot_1 + qdot_2 + qdot_3


class _Layout:
    """Slices of the 'tracking' discrete state group."""

    def __init__(self, n: int):
        names_sizes = [
            ("int_S", 3),
            ("int_tanh", 3),
            ("S_s0", 3),
            ("t0", 1),
            ("active", 1),
            ("X_hat", 3),
            ("X_last", 3),
            ("Xdot_bias", 3),
            ("t_frame", 1),
            ("qdot_r_prev", n),
            ("have_prev", 1),
            ("q_hold", n),
            ("hold_set", 1),
            ("q_nominal", n),
            ("q_nominal_set", 1),
        ]
        self.slices = {}
        start = 0
        for name, size in names_sizes:
            self.slices[name] = slice(start, start + size)
            start += size
        self.size = start

    def __getitem__(self, name):
        return self.slices[name]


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
        output_ports:
        - tau

    Inputs: ``arm_state`` (q, qdot; 2n), ``X_s`` (3, measured visual
    position of the tool point [px]), ``X_s_valid`` (1, > 0.5 when X_s is
    valid), ``X_sd`` (3, desired visual position [px]), ``Xdot_sd`` (3,
    desired visual velocity [px/s]), ``J_img`` (9, the 3 x 3 image Jacobian
    estimate, row-major [px/m], mapping world-frame tool velocity to visual
    velocity, P2 eq. 12). Output: ``tau`` (n, joint torques in the order of
    the model instance's actuation input port, saturated to the effort
    limits), held between ticks.

    Discrete state groups: 0 is theta_hat (``get_theta_hat``), 1 holds the
    sliding integrals and the other tracking memory (``get_tracking``), 2
    is the torque being applied. An initialization event computes the hold
    torque from the inputs at the start, so tau is meaningful from t = 0.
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
        self._K_d = _diagonal(value=g.K_d, size=n, name="K_d")
        self._Gamma = _diagonal(value=g.Gamma, size=m, name="Gamma")

        if theta_hat_initial is None:
            theta_hat_initial = true_parameters(
                plant=plant,
                context=self._context,
                model_instance=model_instance,
            )
        theta_hat_initial = np.asarray(theta_hat_initial, dtype=float)
        if theta_hat_initial.shape != (m,):
            raise ValueError(f"theta_hat_initial must have {m} entries")

        self._layout = _Layout(n)
        tracking0 = np.zeros(self._layout.size)
        if q_nominal is not None:
            tracking0[self._layout["q_nominal"]] = np.asarray(q_nominal)
            tracking0[self._layout["q_nominal_set"]] = 1.0

        self._theta_index = self.DeclareDiscreteState(theta_hat_initial)
        self._tracking_index = self.DeclareDiscreteState(tracking0)
        self._tau_index = self.DeclareDiscreteState(n)

        self._arm_state = self.DeclareVectorInputPort("arm_state", 2 * n)
        self._X_s = self.DeclareVectorInputPort("X_s", 3)
        self._X_s_valid = self.DeclareVectorInputPort("X_s_valid", 1)
        self._X_sd = self.DeclareVectorInputPort("X_sd", 3)
        self._Xdot_sd = self.DeclareVectorInputPort("Xdot_sd", 3)
        self._J_img = self.DeclareVectorInputPort("J_img", 9)
        self.DeclareStateOutputPort("tau", self._tau_index)

        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=0.0, update=self._update
        )
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)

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
        return {name: x[s] for name, s in self._layout.slices.items()}

    def theta_state_index(self) -> int:
        return self._theta_index

    def tracking_state_index(self) -> int:
        return self._tracking_index

    def tau_state_index(self) -> int:
        return self._tau_index

    # -- kinematics --------------------------------------------------------

    def _kinematics(self, q):
        plant = self._plant
        context = self._context
        plant.SetPositions(context, self._instance, q)
        W = plant.world_frame()
        J_full = plant.CalcJacobianTranslationalVelocity(
            context,
            JacobianWrtVariable.kV,
            self._frame_F,
            self._p_FT,
            W,
            W,
        )
        Jw_full = plant.CalcJacobianAngularVelocity(
            context, JacobianWrtVariable.kV, self._frame_F, W, W
        )
        R_WF = self._frame_F.CalcRotationMatrixInWorld(context).matrix()
        return J_full[:, self._v_indices], Jw_full[:, self._v_indices], R_WF

    # -- events ------------------------------------------------------------

    def _initialize(self, context, discrete_state):
        x = self._arm_state.Eval(context)
        q = x[: self._n]
        v = x[self._n :]
        tracking = discrete_state.get_mutable_vector(self._tracking_index)
        values = tracking.CopyToVector()
        L = self._layout
        values[L["q_hold"]] = q
        values[L["hold_set"]] = 1.0
        values[L["active"]] = 0.0
        values[L["have_prev"]] = 0.0
        if values[L["q_nominal_set"]][0] < 0.5:
            values[L["q_nominal"]] = q
            values[L["q_nominal_set"]] = 1.0
        tracking.SetFromVector(values)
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
        tau = -self._K_d * S_q + Y @ theta_hat
        tau = np.clip(tau, -self._tau_limit_v, self._tau_limit_v)
        return tau, Y, S_q

    def _update(self, context, discrete_state):
        n = self._n
        g = self._gains
        h = self._period
        L = self._layout
        x = self._arm_state.Eval(context)
        q = x[:n]
        v = x[n:]
        valid = self._X_s_valid.Eval(context)[0] > 0.5
        theta_hat = context.get_discrete_state(self._theta_index).CopyToVector()
        s = context.get_discrete_state(self._tracking_index).CopyToVector()
        if s[L["q_nominal_set"]][0] < 0.5:
            s[L["q_nominal"]] = q
            s[L["q_nominal_set"]] = 1.0

        if valid:
            X_s = self._X_s.Eval(context)
            X_sd = self._X_sd.Eval(context)
            Xdot_sd = self._Xdot_sd.Eval(context)
            J_img = self._J_img.Eval(context).reshape(3, 3)
            J, J_w, R_WF = self._kinematics(q)
            J_s = J_img @ J  # P2 eq. (13)
            t = context.get_time()
            active = s[L["active"]][0] > 0.5
            if not active:
                X_hat, bias = X_s, np.zeros(3)
                s[L["t_frame"]] = t
            else:
                new_frame = bool(np.any(X_s != s[L["X_last"]]))
                X_hat, bias = visual_state_estimate(
                    X_s=X_s,
                    new_frame=new_frame,
                    X_hat=s[L["X_hat"]],
                    bias=s[L["Xdot_bias"]],
                    J_s_qdot=J_s @ v,
                    frame_interval=t - s[L["t_frame"]][0],
                    period=h,
                    rate=g.visual_velocity_bias_rate,
                    jump=g.visual_jump_px,
                )
                if new_frame:
                    s[L["t_frame"]] = t
            s[L["X_last"]] = X_s
            s[L["X_hat"]] = X_hat
            s[L["Xdot_bias"]] = bias
            Xdot_s = J_s @ v + bias
            dX = X_hat - X_sd
            dXdot = Xdot_s - Xdot_sd
            if not active:
                s[L["t0"]] = t
                s[L["S_s0"]] = dXdot + g.K_p * dX
                s[L["int_S"]] = 0.0
                s[L["int_tanh"]] = 0.0
                s[L["active"]] = 1.0
                s[L["hold_set"]] = 0.0
                s[L["have_prev"]] = 0.0
            Xdot_sr, _, int_S, int_tanh = visual_sliding_reference(
                dX=dX,
                dXdot=dXdot,
                Xdot_sd=Xdot_sd,
                S_s0=s[L["S_s0"]],
                elapsed=t - s[L["t0"]][0],
                int_S=s[L["int_S"]],
                int_tanh=s[L["int_tanh"]],
                period=h,
                gains=g,
            )
            s[L["int_S"]] = int_S
            s[L["int_tanh"]] = int_tanh
            # P2 eq. (19), (24): qdot_r = J_s^-1 Xdot_sr with J_s^-1 =
            # J^# J_img^-1, plus the redundancy terms.
            qdot_r = redundant_joint_reference(
                J=J,
                J_w=J_w,
                R_WF=R_WF,
                q=q,
                q_nominal=s[L["q_nominal"]],
                v_task=_limited(
                    np.linalg.solve(J_img, Xdot_sr), g.max_task_speed
                ),
                gains=g,
                z_des_W=self._z_des_W,
            )
            if s[L["have_prev"]][0] > 0.5:
                qddot_r = (qdot_r - s[L["qdot_r_prev"]]) / h
            else:
                qddot_r = np.zeros(n)
            s[L["qdot_r_prev"]] = qdot_r
            s[L["have_prev"]] = 1.0
            tau_v, Y, S_q = self._torque(
                q=q, v=v, qdot_r=qdot_r, qddot_r=qddot_r, theta_hat=theta_hat
            )
            # P2 eq. (27), forward Euler.
            theta_hat = theta_hat - h * self._Gamma * (Y.T @ S_q)
        else:
            if s[L["hold_set"]][0] < 0.5:
                s[L["q_hold"]] = q  # latch where the feature was lost
                s[L["hold_set"]] = 1.0
            s[L["active"]] = 0.0
            s[L["have_prev"]] = 0.0
            qdot_r = -g.K_hold * (q - s[L["q_hold"]])
            qddot_r = -g.K_hold * v
            tau_v, Y, S_q = self._torque(
                q=q, v=v, qdot_r=qdot_r, qddot_r=qddot_r, theta_hat=theta_hat
            )
            if g.adapt_while_holding:
                theta_hat = theta_hat - h * self._Gamma * (Y.T @ S_q)

        discrete_state.get_mutable_vector(self._theta_index).SetFromVector(
            theta_hat
        )
        discrete_state.get_mutable_vector(self._tracking_index).SetFromVector(s)
        discrete_state.get_mutable_vector(self._tau_index).SetFromVector(
            tau_v[self._u_to_v]
        )


def _limited(v: np.ndarray, limit: float) -> np.ndarray:
    """``v`` scaled down to norm ``limit`` if longer (direction kept)."""
    norm = float(np.linalg.norm(v))
    if norm > limit:
        return v * (limit / norm)
    return v


def _diagonal(*, value, size: int, name: str) -> np.ndarray:
    """A scalar or a vector of ``size`` -> vector of ``size``."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(size, float(arr))
    if arr.shape != (size,):
        raise ValueError(f"{name} must be a scalar or have {size} entries")
    return arr.copy()


__all__ = [
    "AdaptiveGains",
    "AdaptiveVisualTorqueController",
    "damped_pseudo_inverse",
    "redundant_joint_reference",
    "visual_sliding_reference",
    "visual_state_estimate",
]
