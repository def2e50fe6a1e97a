"""The adaptive visual sliding-mode law of P2 sec. III as plain functions.

``AdaptiveVisualTorqueController`` (``adaptive_controller``) runs them at
each tick; its gains are :class:`AdaptiveGains`. The maths:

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
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from push_servo.control import adaptive_law_kernel as _kernel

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
    elbow_joint: int | None = 3
    """Index (velocity order) of the joint whose zero is the arm's
    stretched-out singularity (iiwa joint 4; None: no elbow limit), see
    ``elbow_limited_reference``."""
    elbow_min_bend_deg: float = 15.0
    """The bend the elbow keeps [deg]: a desired point out of reach stops
    the tool at the edge of the workspace instead of taking the arm
    through the straight-arm singularity (where the axis task's null-space
    inverse and then the torques blow up). The tool-down reach of the
    iiwa is 0.81-0.82 m at push heights with a bend of 13-21 deg."""
    elbow_band_deg: float = 10.0
    """Width of the band above ``elbow_min_bend_deg`` in which the limit
    fades in [deg] (so qdot_r, and qddot_r by differencing, stay
    continuous)."""
    floor_height: float | None = None
    """The tool point's lowest height [m] above the arm's base plane (the
    table the arm stands on; z = 0 of the controller's plant, whose world
    is the base frame), see ``floor_limited_task``; None: no floor."""


def gain_vector(*, value, size: int, name: str) -> np.ndarray:
    """A gain given as a scalar or a vector of ``size`` -> vector of
    ``size`` (``K_d``, ``Gamma``)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(size, float(arr))
    if arr.shape != (size,):
        raise ValueError(f"{name} must be a scalar or have {size} entries")
    return arr.copy()


def limited_norm(v: np.ndarray, limit: float) -> np.ndarray:
    """``v`` scaled down to norm ``limit`` if longer (direction kept)."""
    norm = math.sqrt(v.dot(v))  # np.linalg.norm's sum and root
    if norm > limit:
        return v * (limit / norm)
    return v


def floor_limited_task(
    *, v_task: np.ndarray, height: float, floor: float | None, rate: float
) -> np.ndarray:
    """The tool point's velocity ``v_task`` (base frame, z up) with its
    descent limited by a velocity damper of the highest priority: ``v_z
    >= rate (floor - height)``, so the tool point slows as it nears
    ``floor`` and rises back when below it. Its own forward kinematics
    tell the arm how high its tool stands over the table it is mounted
    on, whatever the camera makes of the scene: a desired point under the
    table (a top plane fitted through a scaled depth) stops the tool over
    it instead of driving it in (wide seed 1013: 1.07 kN on the table in
    CONTACT). Above ``floor + |v_z| / rate``, or with ``floor`` None,
    nothing changes."""
    if floor is None:
        return v_task
    floor_rate = rate * (floor - height)
    if v_task[2] >= floor_rate:
        return v_task
    v = v_task.copy()
    v[2] = floor_rate
    return v


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors: ``np.cross``'s products and differences,
    in its order (so the same to the bit), without its per-call cost."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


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
    singularities; the projector is ``I - J^# J``. Computed, without an
    SVD, as ``J^# = J^T (J J^T + lambda^2 I)^-1`` (``damped_inverse``).
    """
    J = _matrix(J)
    if J.shape[0] in (2, 3):
        return _kernel.damped_pseudo_inverse(
            J, float(threshold), float(max_damping)
        )
    J_pinv = damped_inverse(J=J, threshold=threshold, max_damping=max_damping)
    return J_pinv, np.eye(J.shape[1]) - J_pinv @ J


def damped_inverse(
    *, J: np.ndarray, threshold: float, max_damping: float
) -> np.ndarray:
    """J^# of ``damped_pseudo_inverse`` (m x n J, m <= n), without the
    projector.

    With the SVD J = U diag(s) V^T, the normal matrix is ``A = J J^T = U
    diag(s^2) U^T``, so ``V diag(s / (s^2 + lambda^2)) U^T = J^T U
    diag(1 / (s^2 + lambda^2)) U^T = J^T (A + lambda^2 I)^-1``: the same
    J^#, with s_min^2 the smallest eigenvalue of the m x m A. For m = 2
    and 3 (the tool point and the axis task) A's eigenvalue and inverse
    are closed forms; the 3 x 3 one first tries the lower bound ``det(A)
    / (sum of A's principal 2 x 2 minors) <= s_min^2``, and asks LAPACK
    for s_min^2 (Jacobi rotations) only when that bound is below
    threshold^2; other m ask LAPACK.
    """
    J = _matrix(J)
    m = J.shape[0]
    if m in (2, 3):
        return _kernel.damped_inverse(J, float(threshold), float(max_damping))
    A = J @ J.T
    s2_min = max(float(np.linalg.eigvalsh(A)[0]), 0.0)
    threshold2 = threshold * threshold
    lam2 = 0.0
    if s2_min < threshold2:
        lam2 = max_damping**2 * (1.0 - s2_min / threshold2)
    return np.linalg.solve(A + lam2 * np.eye(m), J).T


def _matrix(x) -> np.ndarray:
    """x as a C-contiguous float64 array (the kernels' one layout)."""
    return np.ascontiguousarray(x, dtype=np.float64)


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
    K_p, K_1, K_2, mu = gains.K_p, gains.K_1, gains.K_2, gains.mu
    decay = math.exp(-gains.k * elapsed)
    Xdot_sr, S_sdelta, S_next, tanh_next = [], [], [], []
    # Per coordinate, on floats (three of them: NumPy's per-call cost
    # would be most of the time).
    columns = (dX, dXdot, Xdot_sd, S_s0, int_S, int_tanh)
    for x, xdot, xdot_d, s0, i_s, i_t in zip(
        *(np.asarray(a, dtype=float).tolist() for a in columns), strict=True
    ):
        S_sd = s0 * decay
        delta = (xdot + K_p * x) - S_sd
        i_s = i_s + period * delta
        i_t = i_t + period * math.tanh(mu * delta)
        Xdot_sr.append(xdot_d - K_p * x + S_sd - K_1 * i_s - K_2 * i_t)
        S_sdelta.append(delta)
        S_next.append(i_s)
        tanh_next.append(i_t)
    return (
        np.array(Xdot_sr),
        np.array(S_sdelta),
        np.array(S_next),
        np.array(tanh_next),
    )


def elbow_limited_reference(
    *,
    J: np.ndarray,
    q: np.ndarray,
    q_nominal: np.ndarray,
    v_task: np.ndarray,
    qdot_1: np.ndarray,
    N: np.ndarray,
    gains: AdaptiveGains,
) -> tuple[np.ndarray, np.ndarray]:
    """The tool point task under the elbow's bend limit: (qdot_1, N).

    The bend ``b = s q_e`` of the elbow joint e (s the sign of its nominal
    posture, the side the elbow bends to) may fall at most at the rate
    ``K_p (b - b_min)`` (``b_min = elbow_min_bend_deg``; inside the limit
    it must rise at ``K_p (b_min - b)``): a velocity damper, the classic
    joint-limit task of the highest priority. The elbow's rate is ``qdot_e
    = s max(s qdot_1[e], K_p (b_min - b))`` (``qdot_1 = J^# v_task``, the
    free solution), the tool point task is solved in the other joints,
    ``qdot_l = e qdot_e + (J P)^# (v_task - J e qdot_e)`` with ``P = I - e
    e^T``, and the null-space projector of both is ``N_l = I - (J P)^# (J
    P) - e e^T``. Where the damper does not bind, ``J qdot_l = v_task``
    (the min-norm solution with its own elbow rate is the free one); where
    it binds, the stretching part of ``v_task`` is not realised, so a
    desired point out of reach stops the tool at the edge of the
    workspace (P2 assumes a target inside it). The limited solution fades
    in over ``elbow_band_deg`` above the limit: ``(1 - h) (qdot_1, N) + h
    (qdot_l, N_l)``, h from 0 at ``b_min + band`` to 1 at ``b_min``, so
    qdot_r stays continuous. Above the band the inputs are returned as
    they are.
    """
    return _kernel.elbow_limited_reference(
        _matrix(J),
        _matrix(q),
        _matrix(q_nominal),
        _matrix(v_task),
        _matrix(qdot_1),
        _matrix(N),
        int(gains.elbow_joint),
        math.radians(gains.elbow_min_bend_deg),
        math.radians(gains.elbow_band_deg),
        float(gains.K_p),
        float(gains.singular_value_threshold),
        float(gains.max_damping),
    )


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
    elbow = gains.elbow_joint
    return _kernel.redundant_joint_reference(
        _matrix(J),
        _matrix(J_w),
        _matrix(R_WF),
        _matrix(q),
        _matrix(q_nominal),
        _matrix(v_task),
        _matrix(z_des_W),
        float(gains.K_axis),
        float(gains.K_posture),
        -1 if elbow is None else int(elbow),
        math.radians(gains.elbow_min_bend_deg),
        math.radians(gains.elbow_band_deg),
        float(gains.K_p),
        float(gains.singular_value_threshold),
        float(gains.max_damping),
    )
