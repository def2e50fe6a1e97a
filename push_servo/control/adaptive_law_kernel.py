"""The small dense maths of ``adaptive_law``, compiled with Numba.

The functions here are the numeric cores of ``adaptive_law``'s
``damped_inverse``, ``damped_pseudo_inverse``, ``elbow_limited_reference``
and ``redundant_joint_reference`` (the maths is in their docstrings), on
plain float64 arrays and floats, in loops. ``adaptive_law`` unpacks the
gains and calls them; the matrices are small (3 x 7), so Python's and
NumPy's per-call costs, not the arithmetic, were the time.

Compiled on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _damping(s2_min, threshold2, max_damping):
    """lambda^2 of ``damped_pseudo_inverse`` from s_min^2."""
    if s2_min < threshold2:
        return max_damping**2 * (1.0 - s2_min / threshold2)
    return 0.0


@numba.njit(cache=True)
def _smallest_eigenvalue_3(A):
    """The smallest eigenvalue of the symmetric 3 x 3 A, by cyclic Jacobi
    rotations (to rounding, as LAPACK's)."""
    B = A.copy()
    for _ in range(50):
        off = B[0, 1] ** 2 + B[0, 2] ** 2 + B[1, 2] ** 2
        if off == 0.0 or off <= 1e-36 * (
            B[0, 0] ** 2 + B[1, 1] ** 2 + B[2, 2] ** 2
        ):
            break
        for p, r in ((0, 1), (0, 2), (1, 2)):
            if B[p, r] == 0.0:
                continue
            theta = (B[r, r] - B[p, p]) / (2.0 * B[p, r])
            t = math.copysign(1.0, theta) / (
                abs(theta) + math.sqrt(theta * theta + 1.0)
            )
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):
                bkp, bkr = B[k, p], B[k, r]
                B[k, p] = c * bkp - s * bkr
                B[k, r] = s * bkp + c * bkr
            for k in range(3):
                bpk, brk = B[p, k], B[r, k]
                B[p, k] = c * bpk - s * brk
                B[r, k] = s * bpk + c * brk
    return min(B[0, 0], B[1, 1], B[2, 2])


@numba.njit(cache=True)
def _mat_vec(A, x):
    """A @ x."""
    rows, cols = A.shape
    y = np.empty(rows)
    for r in range(rows):
        s = 0.0
        for c in range(cols):
            s += A[r, c] * x[c]
        y[r] = s
    return y


@numba.njit(cache=True)
def _mat_mat(A, B):
    """A @ B."""
    rows, inner = A.shape
    cols = B.shape[1]
    C = np.empty((rows, cols))
    for r in range(rows):
        for c in range(cols):
            s = 0.0
            for k in range(inner):
                s += A[r, k] * B[k, c]
            C[r, c] = s
    return C


@numba.njit(cache=True)
def damped_inverse(J, threshold, max_damping):
    """J^# = J^T (J J^T + lambda^2 I)^-1 of an m x n J (m = 2 or 3, m <=
    n), n x m; ``adaptive_law.damped_inverse``."""
    m = J.shape[0]
    A = _mat_mat(J, J.T)
    threshold2 = threshold * threshold
    inverse = np.empty((m, m))
    if m == 3:
        a, b, c, d, e, f = A[0, 0], A[0, 1], A[0, 2], A[1, 1], A[1, 2], A[2, 2]
        df_e2, ce_bf, be_cd = d * f - e * e, c * e - b * f, b * e - c * d
        det = a * df_e2 + b * ce_bf + c * be_cd
        minors = df_e2 + (a * f - c * c) + (a * d - b * b)
        if minors > 0.0 and det >= threshold2 * minors:
            lam2 = 0.0
        else:
            s2_min = max(_smallest_eigenvalue_3(A), 0.0)
            lam2 = _damping(s2_min, threshold2, max_damping)
        if lam2 > 0.0:
            a, d, f = a + lam2, d + lam2, f + lam2
            df_e2, ce_bf, be_cd = d * f - e * e, c * e - b * f, b * e - c * d
            det = a * df_e2 + b * ce_bf + c * be_cd
        af_c2, bc_ae, ad_b2 = a * f - c * c, b * c - a * e, a * d - b * b
        inverse[0, 0] = df_e2 / det
        inverse[0, 1] = ce_bf / det
        inverse[0, 2] = be_cd / det
        inverse[1, 0] = ce_bf / det
        inverse[1, 1] = af_c2 / det
        inverse[1, 2] = bc_ae / det
        inverse[2, 0] = be_cd / det
        inverse[2, 1] = bc_ae / det
        inverse[2, 2] = ad_b2 / det
    elif m == 2:
        a, b, c = A[0, 0], A[0, 1], A[1, 1]
        det = a * c - b * b
        s2_max = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)
        s2_min = max(det / s2_max, 0.0) if s2_max > 0.0 else 0.0
        lam2 = _damping(s2_min, threshold2, max_damping)
        a, c = a + lam2, c + lam2
        det = a * c - b * b
        inverse[0, 0] = c / det
        inverse[0, 1] = -b / det
        inverse[1, 0] = -b / det
        inverse[1, 1] = a / det
    else:
        raise ValueError("the kernel's damped_inverse takes 2 or 3 rows")
    return _mat_mat(J.T, inverse)


@numba.njit(cache=True)
def damped_pseudo_inverse(J, threshold, max_damping):
    """(J^#, I - J^# J); ``adaptive_law.damped_pseudo_inverse``."""
    J_pinv = damped_inverse(J, threshold, max_damping)
    return J_pinv, np.eye(J.shape[1]) - _mat_mat(J_pinv, J)


@numba.njit(cache=True)
def elbow_limited_reference(
    J, q, q_nominal, v_task, qdot_1, N, elbow_joint, b_min, band, K_p,
    threshold, max_damping
):  # fmt: skip
    """(qdot_1, N) under the elbow's bend limit (b_min, band in rad);
    ``adaptive_law.elbow_limited_reference``."""
    e = elbow_joint
    s = 1.0 if q_nominal[e] >= 0.0 else -1.0
    bend = s * q[e]
    if bend >= b_min + band:
        return qdot_1, N
    h = min(1.0, (b_min + band - bend) / band)
    qdot_e = s * max(s * qdot_1[e], K_p * (b_min - bend))
    J_P = J.copy()
    J_P[:, e] = 0.0
    J_P_pinv, N_P = damped_pseudo_inverse(J_P, threshold, max_damping)
    m, n = J.shape
    rest = np.empty(m)
    for r in range(m):
        rest[r] = v_task[r] - J[r, e] * qdot_e
    qdot_l = _mat_vec(J_P_pinv, rest)
    qdot_l[e] += qdot_e
    N_P[e, e] -= 1.0
    qdot = (1.0 - h) * qdot_1 + h * qdot_l
    return qdot, (1.0 - h) * N + h * N_P


@numba.njit(cache=True)
def redundant_joint_reference(
    J, J_w, R_WF, q, q_nominal, v_task, z_des_W, K_axis, K_posture,
    elbow_joint, b_min, band, K_p, threshold, max_damping
):  # fmt: skip
    """qdot_r of the three prioritised tasks (no elbow limit when
    ``elbow_joint`` < 0); ``adaptive_law.redundant_joint_reference``."""
    n = J.shape[1]
    J_pinv, N = damped_pseudo_inverse(J, threshold, max_damping)
    qdot_1 = _mat_vec(J_pinv, v_task)
    if elbow_joint >= 0:
        qdot_1, N = elbow_limited_reference(
            J, q, q_nominal, v_task, qdot_1, N, elbow_joint, b_min, band,
            K_p, threshold, max_damping
        )  # fmt: skip
    # z_F x z_des, in np.cross's order.
    z0, z1, z2 = R_WF[0, 2], R_WF[1, 2], R_WF[2, 2]
    d0, d1, d2 = z_des_W[0], z_des_W[1], z_des_W[2]
    turn = np.empty(3)
    turn[0] = K_axis * (z1 * d2 - z2 * d1)
    turn[1] = K_axis * (z2 * d0 - z0 * d2)
    turn[2] = K_axis * (z0 * d1 - z1 * d0)
    J_a = np.empty((2, n))
    w_a = np.empty(2)
    for r in range(2):
        x = 0.0
        for k in range(3):
            x += R_WF[k, r] * turn[k]
        w_a[r] = x
        for c in range(n):
            x = 0.0
            for k in range(3):
                x += R_WF[k, r] * J_w[k, c]
            J_a[r, c] = x
    J_aN = _mat_mat(J_a, N)
    J_aN_pinv = damped_inverse(J_aN, threshold, max_damping)
    axis_error = w_a - _mat_vec(J_a, qdot_1)
    qdot_2 = _mat_vec(J_aN_pinv, axis_error)
    N_2 = N - _mat_mat(J_aN_pinv, J_aN)
    posture = np.empty(n)
    for r in range(n):
        posture[r] = K_posture * (q_nominal[r] - q[r])
    qdot_3 = _mat_vec(N_2, posture)
    return qdot_1 + qdot_2 + qdot_3
