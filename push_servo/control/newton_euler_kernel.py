"""The Newton-Euler regressor's numeric core, compiled with Numba.

``rigid_regressor`` evaluates ``sum_p sign_p Y_ID(q, qdot_p, qddot_p,
gravity_p)`` for the chain that ``NewtonEulerRegressor`` reads from the
plant (see ``newton_euler_regressor`` for the maths and the parameter
layout). It works on plain float64 and int64 arrays, in loops over the
bodies and the passes:

1. forward, bodies in ``order`` (each after its parent): the motion
   transform of the joint, ``X_{C <- P}(q) = B_0 + sin q B_1 + (1 - cos
   q) B_2``, and from the world ``X_k = X_{C <- P} X_P``; per pass the
   spatial velocity ``V_k = X_{C <- P} V_P + s_k qdot_j`` and
   acceleration ``A_k = X_{C <- P} A_P + s_k qddot_j + V_k x s_k qdot_j``
   (Featherstone's, the base's being ``gravity_p [0; -g]``), s_k the
   joint's screw in the child frame about its origin;
2. per body, the 6 x 10 body regressor of each pass (``body_regressor``)
   from w, wdot and the classic ``a = a' + w x v``, summed with the signs;
3. the torque rows: ``Y[j, body k] = (X_k X_c^-1 s_c)^T A_k`` for each
   joint j (child c) carrying body k, zero for the others.

Compiled on first use and cached on disk (``cache=True``), so a fresh
process loads the machine code instead of compiling it again.
"""

from __future__ import annotations

import math

import numba
import numpy as np

PARAMETERS_PER_BODY = 10


@numba.njit(cache=True)
def _add_body_regressor(A, w, wd, a, sign):
    """A += sign * body_regressor(omega=w, omegadot=wd, a=a), A 6 x 10."""
    w0, w1, w2 = w[0], w[1], w[2]
    d0, d1, d2 = wd[0], wd[1], wd[2]
    a0, a1, a2 = a[0], a[1], a[2]
    # Moment rows: h x a = -[a]x h, and I wdot + w x (I w).
    A[0, 2] += sign * a2
    A[0, 3] -= sign * a1
    A[1, 1] -= sign * a2
    A[1, 3] += sign * a0
    A[2, 1] += sign * a1
    A[2, 2] -= sign * a0
    # I x = L(x) [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]; w x (L(w) p) = [w]x L(w).
    # L(w) rows: [w0, 0, 0, w1, w2, 0], [0, w1, 0, w0, 0, w2],
    # [0, 0, w2, 0, w0, w1].
    # Row 0 of [w]x L(w): -w2 L1 + w1 L2.
    A[0, 4] += sign * d0
    A[0, 5] += sign * (-w2 * w1)
    A[0, 6] += sign * (w1 * w2)
    A[0, 7] += sign * (d1 - w2 * w0)
    A[0, 8] += sign * (d2 + w1 * w0)
    A[0, 9] += sign * (-w2 * w2 + w1 * w1)
    # Row 1: w2 L0 - w0 L2.
    A[1, 4] += sign * (w2 * w0)
    A[1, 5] += sign * d1
    A[1, 6] += sign * (-w0 * w2)
    A[1, 7] += sign * (d0 + w2 * w1)
    A[1, 8] += sign * (w2 * w2 - w0 * w0)
    A[1, 9] += sign * (d2 - w0 * w1)
    # Row 2: -w1 L0 + w0 L1.
    A[2, 4] += sign * (-w1 * w0)
    A[2, 5] += sign * (w0 * w1)
    A[2, 6] += sign * d2
    A[2, 7] += sign * (-w1 * w1 + w0 * w0)
    A[2, 8] += sign * (d0 - w1 * w2)
    A[2, 9] += sign * (d1 + w0 * w2)
    # Force rows: m a, and ([wdot]x + [w]x^2) h.
    A[3, 0] += sign * a0
    A[4, 0] += sign * a1
    A[5, 0] += sign * a2
    A[3, 1] += sign * (-w1 * w1 - w2 * w2)
    A[3, 2] += sign * (-d2 + w0 * w1)
    A[3, 3] += sign * (d1 + w0 * w2)
    A[4, 1] += sign * (d2 + w0 * w1)
    A[4, 2] += sign * (-w0 * w0 - w2 * w2)
    A[4, 3] += sign * (-d0 + w1 * w2)
    A[5, 1] += sign * (-d1 + w0 * w2)
    A[5, 2] += sign * (d0 + w1 * w2)
    A[5, 3] += sign * (-w0 * w0 - w1 * w1)


@numba.njit(cache=True)
def _motion_cross(V, s, out):
    """out = V x s, the spatial motion cross product of 6-vectors."""
    out[0] = V[1] * s[2] - V[2] * s[1]
    out[1] = V[2] * s[0] - V[0] * s[2]
    out[2] = V[0] * s[1] - V[1] * s[0]
    out[3] = V[1] * s[5] - V[2] * s[4] + V[4] * s[2] - V[5] * s[1]
    out[4] = V[2] * s[3] - V[0] * s[5] + V[5] * s[0] - V[3] * s[2]
    out[5] = V[0] * s[4] - V[1] * s[3] + V[3] * s[1] - V[4] * s[0]


@numba.njit(cache=True)
def rigid_regressor(
    q, qdot, qddot, gravity, sign, basis, joint_of, parent, order, screw,
    carries, minus_g, out
):  # fmt: skip
    """Writes sum_p sign_p Y_ID(q, qdot[p], qddot[p], gravity[p]) (n x 10
    nb) into ``out``.

    Args (all float64 / int64 arrays):
        q: (n,) joint positions.
        qdot, qddot: (P, n), each pass's joint velocity and acceleration.
        gravity, sign: (P,), each pass's gravity factor and sign.
        basis: (nb, 3, 6, 6), B_0, B_1, B_2 of each body's X_{C <- P}
            (a weld's: X_{C <- P}, 0, 0).
        joint_of: (nb,), the dof moving each body (-1: a weld).
        parent: (nb,), each body's parent slot (nb: the world).
        order: (nb,), the bodies, each after its parent.
        screw: (nb, 6), each body's joint screw in its frame, about its
            origin ([axis; origin x axis]; zero for a weld).
        carries: (n, nb), 1.0 where joint j carries body k.
        minus_g: (6,), [0; -g].
        out: (n, >= 10 nb), its first 10 nb columns written.
    """
    nb = parent.shape[0]
    passes = sign.shape[0]
    X = np.empty((nb, 6, 6))
    V = np.empty((passes, nb, 6))
    Acc = np.empty((passes, nb, 6))
    blocks = np.zeros((nb, 6, PARAMETERS_PER_BODY))
    L = np.empty((6, 6))
    Vp = np.empty(6)
    Ap = np.empty(6)
    cross = np.empty(6)
    w = np.empty(3)
    wd = np.empty(3)
    a = np.empty(3)
    for index in range(nb):
        k = order[index]
        j = joint_of[k]
        if j >= 0:
            s_q = math.sin(q[j])
            c_q = 1.0 - math.cos(q[j])
            for r in range(6):
                for c in range(6):
                    L[r, c] = (
                        basis[k, 0, r, c]
                        + s_q * basis[k, 1, r, c]
                        + c_q * basis[k, 2, r, c]
                    )
        else:
            for r in range(6):
                for c in range(6):
                    L[r, c] = basis[k, 0, r, c]
        p = parent[k]
        if p == nb:
            X[k] = L
        else:
            for r in range(6):
                for c in range(6):
                    x = 0.0
                    for m in range(6):
                        x += L[r, m] * X[p, m, c]
                    X[k, r, c] = x
        for pp in range(passes):
            if p == nb:
                for r in range(6):
                    Vp[r] = 0.0
                    Ap[r] = gravity[pp] * minus_g[r]
            else:
                for r in range(6):
                    Vp[r] = V[pp, p, r]
                    Ap[r] = Acc[pp, p, r]
            for r in range(6):
                x = 0.0
                y = 0.0
                for m in range(6):
                    x += L[r, m] * Vp[m]
                    y += L[r, m] * Ap[m]
                V[pp, k, r] = x
                Acc[pp, k, r] = y
            if j >= 0:
                qd = qdot[pp, j]
                qdd = qddot[pp, j]
                for r in range(6):
                    V[pp, k, r] += screw[k, r] * qd
                _motion_cross(V[pp, k], screw[k], cross)
                for r in range(6):
                    Acc[pp, k, r] += screw[k, r] * qdd + cross[r] * qd
            for r in range(3):
                w[r] = V[pp, k, r]
                wd[r] = Acc[pp, k, r]
            # The classic origin acceleration a = a' + w x v.
            Vk = V[pp, k]
            a[0] = Acc[pp, k, 3] + Vk[1] * Vk[5] - Vk[2] * Vk[4]
            a[1] = Acc[pp, k, 4] + Vk[2] * Vk[3] - Vk[0] * Vk[5]
            a[2] = Acc[pp, k, 5] + Vk[0] * Vk[4] - Vk[1] * Vk[3]
            _add_body_regressor(blocks[k], w, wd, a, sign[pp])
    # Joint screws about the world origin, S_j = X_c^-1 s_c, with X^-1 =
    # P X^T P (P swapping the halves), then z = X_k S_j.
    S = np.empty(6)
    z = np.empty(6)
    out[:, : PARAMETERS_PER_BODY * nb] = 0.0
    for k in range(nb):
        j = joint_of[k]
        if j < 0:
            continue
        for r in range(6):
            rs = (r + 3) % 6
            x = 0.0
            for m in range(6):
                x += X[k, m, rs] * screw[k, (m + 3) % 6]
            S[r] = x
        for b in range(nb):
            if carries[j, b] == 0.0:
                continue
            for r in range(6):
                x = 0.0
                for m in range(6):
                    x += X[b, r, m] * S[m]
                z[r] = x
            for i in range(PARAMETERS_PER_BODY):
                x = 0.0
                for r in range(6):
                    x += z[r] * blocks[b, r, i]
                out[j, PARAMETERS_PER_BODY * b + i] = x


@numba.njit(cache=True)
def arm_regressor(
    q, v, v_r, vdot_r, basis, joint_of, parent, order, screw, carries,
    minus_g, out
):  # fmt: skip
    """Writes Y_r of P2 eq. (17), ``[Y_rigid | diag(v_r) | diag(vdot_r)]``
    (n x 10 nb + 2 n), into ``out``: the rigid columns by polarization,

        Y_ID(q, (v + v_r) / 2, vdot_r, gravity) - Y_ID(q, (v - v_r) / 2,
        0, no gravity),

    then the friction and rotor columns (``regressor``'s theta layout).
    The chain arguments are ``rigid_regressor``'s.
    """
    n = q.shape[0]
    qdot = np.empty((2, n))
    qddot = np.zeros((2, n))
    for i in range(n):
        qdot[0, i] = 0.5 * (v[i] + v_r[i])
        qdot[1, i] = 0.5 * (v[i] - v_r[i])
        qddot[0, i] = vdot_r[i]
    rigid_regressor(
        q, qdot, qddot, np.array([1.0, 0.0]), np.array([1.0, -1.0]),
        basis, joint_of, parent, order, screw, carries, minus_g, out
    )  # fmt: skip
    rigid = PARAMETERS_PER_BODY * parent.shape[0]
    out[:, rigid:] = 0.0
    for i in range(n):
        out[i, rigid + i] = v_r[i]
        out[i, rigid + n + i] = vdot_r[i]
