"""Recursive Newton-Euler regressor of an arm (P2 eq. 16-17), in NumPy.

The rigid-body part of P2 eq. (16), M(q) qddot + C(q, qdot) qdot + g(q),
is linear in each body's ten inertial parameters

    phi_k = [m, m cx, m cy, m cz, Ixx, Iyy, Izz, Ixy, Ixz, Iyz]

(mass, first moment ``m p_BoBcm_B`` and rotational inertia ``I_BBo_B``
about the body origin Bo in the body frame B, products of inertia as the
matrix entries, Drake's convention). This module computes the matrix
Y_ID(q, qdot, qddot) with ``Y_ID phi = M qddot + c(q, qdot) + g`` by the
classic linear-in-parameters Newton-Euler recursion:

1. forward, along the chain: each body's angular velocity w, angular
   acceleration wdot and the acceleration a of its origin, with gravity
   entered as an upward acceleration ``-g`` of the base;
2. per body, the 6x10 body regressor (``body_regressor``) mapping phi_k to
   the spatial force about Bo that the body needs,

       f = m a + wdot x h + w x (w x h),
       n = I wdot + w x (I w) + h x a,        h = m c;

3. backward: each joint's torque is the sum, over the bodies it carries,
   of that force projected onto its axis.

For P2 eq. (17), with the Christoffel C (see ``regressor``), polarization
gives the regressor from two such passes at the same q:

    Y_r,rigid = Y_ID(q, (qdot + qdot_r) / 2, qddot_r, with gravity)
              - Y_ID(q, (qdot - qdot_r) / 2, 0, no gravity).

Implementation. With spatial vectors [angular; linear], S_j the unit screw
of joint j about the world origin and X_k the motion transform from the
world origin to (Bo_k, B_k), the screw of joint j seen in body k is
``Z[k, :, j] = X_k S_j`` (zero unless j carries k). Body k's velocity is
``V_k = sum_j Z[k, :, j] qdot_j`` and its acceleration (Featherstone's
[wdot; a'], the classic one being a = a' + w x v) is

    X_k (sum_j S_j qddot_j + sum_ij (S_i x S_j) qdot_i qdot_j + [0; -g]),

the sums over the joints j carrying k and the joints i carrying joint j's
child (S_i x S_j qdot_i qdot_j is the derivative of S_j). The body
regressor is a fixed linear map ``K`` (24 x 60) of the features [wdot, a',
w (x) [w; v]], and the torque rows are ``Z[k]^T`` times it. The position-
dependent part (the X_k, each joint's X_{C <- P}(q) being linear in
(1, sin q, 1 - cos q), composed by pointer jumping along the parents in
log2(depth) batched 6x6 products; S; and X_k applied to the columns
[S_i x S_j | S_j | [0; -g]]) is computed once per q and cached; the two
polarization passes share it and enter the rest, a few small matrix
products, through ``sum_p sign_p qdot_p qdot_p^T``.

Supported: revolute joints of the arm and weld joints (bodies welded to
the arm, e.g. a tool on the flange, are zero-dof links, and bodies welded
to the world are folded into their children's fixed frames). Anything
else raises ValueError.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody

PARAMETERS_PER_BODY = 10


def _levi_civita() -> np.ndarray:
    """E (9 x 3): a x b = (a b^T).ravel() @ E."""
    E = np.zeros((9, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        E[3 * i + j, k] = 1.0
        E[3 * j + i, k] = -1.0
    return E


_CROSS = _levi_civita()


def _motion_levi_civita() -> np.ndarray:
    """E6 (36 x 6): motion cross a x b = (a b^T).ravel() @ E6."""
    E = np.zeros((6, 6, 6))
    eps = _CROSS.reshape(3, 3, 3)
    E[:3, :3, :3] = eps  # wa x wb
    E[:3, 3:, 3:] = eps  # wa x vb
    E[3:, :3, 3:] = eps  # va x wb
    return E.reshape(36, 6)


# crm(s) = (s @ _CRM).reshape(6, 6), the matrix of s x (.).
_CRM = _motion_levi_civita().reshape(6, 6, 6).transpose(0, 2, 1).reshape(6, 36)
_SWAP = np.array([3, 4, 5, 0, 1, 2])
_HALF_SUM_DIFFERENCE = np.array([[0.5, 0.5], [0.5, -0.5]])
_PLUS_MINUS = np.array([1.0, -1.0])
# (1, sin q, 1 - cos q) = _OFFSET + _SCALE * sin(q + _PHASE).
_OFFSET = np.array([1.0, 0.0, 1.0])
_SCALE = np.array([0.0, 1.0, -1.0])
_PHASE = np.array([0.0, 0.0, 0.5 * np.pi])


def _skew(w: np.ndarray) -> np.ndarray:
    """[w]x, the matrix of w x (.)."""
    return np.array(
        [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]
    )


def _motion_transform(X_AB: np.ndarray) -> np.ndarray:
    """The 6x6 motion transform X_{B <- A} = [R^T, 0; -R^T [p]x, R^T] of
    the pose X_AB = (R, p) (4x4): spatial velocities [w; v] about Ao in A
    to about Bo in B."""
    Rt = X_AB[:3, :3].T
    X = np.zeros((6, 6))
    X[:3, :3] = Rt
    X[3:, 3:] = Rt
    X[3:, :3] = -Rt @ _skew(X_AB[:3, 3])
    return X


def body_regressor(
    *, omega: np.ndarray, omegadot: np.ndarray, a: np.ndarray
) -> np.ndarray:
    """Returns the 6x10 body regressor A with [n; f] = A phi.

    ``[n; f]`` is the spatial force about the body origin Bo (moment n,
    force f) that gives the body the angular velocity ``omega``, angular
    acceleration ``omegadot`` and origin acceleration ``a`` (all in the
    body frame; gravity enters as ``a`` minus g), with phi the body's ten
    parameters of P2 eq. (16)-(17) (module docstring):

        f = m a + wdot x h + w x (w x h),
        n = I_BBo wdot + w x (I_BBo w) + h x a.
    """
    w = np.asarray(omega, dtype=float)
    wd = np.asarray(omegadot, dtype=float)
    a = np.asarray(a, dtype=float)
    A = np.zeros((6, PARAMETERS_PER_BODY))

    def inertia_times(x):
        # I x = L(x) [Ixx, Iyy, Izz, Ixy, Ixz, Iyz].
        return np.array(
            [
                [x[0], 0.0, 0.0, x[1], x[2], 0.0],
                [0.0, x[1], 0.0, x[0], 0.0, x[2]],
                [0.0, 0.0, x[2], 0.0, x[0], x[1]],
            ]
        )

    W = _skew(w)
    A[:3, 1:4] = -_skew(a)
    A[:3, 4:] = inertia_times(wd) + W @ inertia_times(w)
    A[3:, 0] = a
    A[3:, 1:4] = _skew(wd) + W @ W
    return A


def _feature_map() -> np.ndarray:
    """K (24 x 60): body_regressor(...).ravel() = features @ K, features =
    [wdot (3), a' (3), w_i w_l (9), w_i v_l (9)] with a = a' + w x v."""
    zero = np.zeros(3)
    eye = np.eye(3)
    rows = []
    for i in range(3):
        rows.append(body_regressor(omega=zero, omegadot=eye[i], a=zero))
    for i in range(3):
        rows.append(body_regressor(omega=zero, omegadot=zero, a=eye[i]))
    quadratic = []
    velocity = []
    for i in range(3):
        for j in range(3):
            plus = body_regressor(omega=eye[i] + eye[j], omegadot=zero, a=zero)
            minus = body_regressor(omega=eye[i] - eye[j], omegadot=zero, a=zero)
            quadratic.append(0.25 * (plus - minus))  # polarization
            velocity.append(
                body_regressor(
                    omega=zero, omegadot=zero, a=np.cross(eye[i], eye[j])
                )
            )
    # Features w_i V_l, V = [w; v], in the order i * 6 + l.
    for i in range(3):
        rows += quadratic[3 * i : 3 * i + 3] + velocity[3 * i : 3 * i + 3]
    return np.array([r.ravel() for r in rows])


def _inboard_joint(plant: MultibodyPlant, body: RigidBody):
    joints = [
        plant.get_joint(j)
        for j in plant.GetJointIndices()
        if plant.get_joint(j).child_body().index() == body.index()
    ]
    if len(joints) != 1:
        raise ValueError(
            f"body {body.name()} has {len(joints)} inboard joints; the "
            "Newton-Euler regressor needs a tree with one joint per body "
            "(reversed joints are not supported)"
        )
    return joints[0]


def _pose(frame) -> np.ndarray:
    return frame.GetFixedPoseInBodyFrame().GetAsMatrix4()


class NewtonEulerRegressor:
    """The rigid part of Y_r (P2 eq. 17) by recursive Newton-Euler.

    The chain (each body's parent, its joint's fixed frames and axis) is
    read from the plant once, at construction; the plant is not
    referenced afterwards. Rows are in the order of ``joints``, columns
    ten per body of ``bodies``, in their order.
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        joints: list,
        bodies: list[RigidBody],
    ):
        """
        Args:
            plant: a finalized ``MultibodyPlant``; its gravity field gives g.
            joints: the arm's joints (revolute), in the order of q and v.
            bodies: the bodies of theta; each must be moved by revolute
                joints of ``joints`` and welds only.

        Raises:
            ValueError: another joint type, or a joint not in ``joints``,
                moves a body; or a joint of ``joints`` moves none.
        """
        n = len(joints)
        nb = len(bodies)
        dof = {int(j.index()): i for i, j in enumerate(joints)}
        slot = {int(b.index()): k for k, b in enumerate(bodies)}
        parent = np.full(nb, nb)  # slot nb: the world (identity)
        local = np.empty((nb, 4, 4))  # X_PC, or X_PF for a revolute
        X_MC = np.empty((nb, 4, 4))
        axis = np.zeros((nb, 3))
        joint_of = np.full(nb, -1)
        for k, body in enumerate(bodies):
            joint = _inboard_joint(plant, body)
            X_PF = _pose(joint.frame_on_parent())
            X_MC[k] = np.linalg.inv(_pose(joint.frame_on_child()))
            if joint.type_name() == "revolute":
                if int(joint.index()) not in dof:
                    raise ValueError(
                        f"joint {joint.name()} moves body {body.name()} "
                        "but is not one of the arm's joints"
                    )
                joint_of[k] = dof[int(joint.index())]
                axis[k] = joint.revolute_axis()
                local[k] = X_PF
            elif joint.type_name() == "weld":
                local[k] = X_PF @ joint.X_FM().GetAsMatrix4() @ X_MC[k]
            else:
                raise ValueError(
                    f"joint {joint.name()} is a {joint.type_name()} joint; "
                    "the Newton-Euler regressor supports revolute and weld"
                )
            P = joint.parent_body()
            if int(P.index()) in slot:
                parent[k] = slot[int(P.index())]
            else:
                # A body welded to the world: fold its pose into X_PF.
                local[k] = _static_pose(plant, P) @ local[k]
        if sorted(joint_of[joint_of >= 0]) != list(range(n)):
            raise ValueError("each arm joint must move exactly one body")
        _check_tree(parent)
        # D[j, k]: joint j carries body k (is on k's path to the world).
        D = np.zeros((n, nb))
        for k in range(nb):
            b = k
            while b != nb:
                if joint_of[b] >= 0:
                    D[joint_of[b], k] = 1.0
                b = parent[b]
        child = np.empty(n, dtype=int)
        child[joint_of[joint_of >= 0]] = np.flatnonzero(joint_of >= 0)
        self._n, self._nb = n, nb
        # X_k = X_{C <- W}, the motion transform from the world origin to
        # (Bo, B) of body k: X_{C <- P}(q) = X_{C <- M} X_{M <- F}(q)
        # X_{F <- P}, with X_{M <- F} = diag(R_FM^T, R_FM^T) and R_FM^T =
        # I - sin q [u]x + (1 - cos q) [u]x^2: three fixed matrices with
        # coefficients (1, sin q, 1 - cos q) (a weld: X_{C <- P}, 0, 0);
        # one more slot, the world, holds I.
        basis = np.zeros((nb + 1, 3, 6, 6))
        for k in range(nb):
            if joint_of[k] < 0:
                basis[k, 0] = _motion_transform(local[k])
                continue
            U = _skew(axis[k])
            for i, R in enumerate((np.eye(3), -U, U @ U)):
                basis[k, i] = (
                    _motion_transform(X_MC[k])
                    @ np.kron(np.eye(2), R)
                    @ _motion_transform(local[k])
                )
        basis[nb, 0] = np.eye(6)
        self._local_basis = basis.reshape(nb + 1, 3, 36)
        self._q_index = np.append(np.maximum(joint_of, 0), 0)
        # Pointer jumping: X[k] = X[k] @ X[a[k]] for a = parent, then
        # a = a[a], ..., turns each X_{C <- P} into X_{C <- W} in
        # log2(depth) steps.
        ancestor = np.append(parent, nb)
        self._jumps = []
        while np.any(ancestor != nb):
            self._jumps.append(ancestor)
            ancestor = ancestor[ancestor]
        # Joint j's screw in its child C about Bo_C, [a; o x a] (axis a,
        # o the origin of M), halves swapped: X_{W <- C} = P X_C^T P
        # with P swapping the halves.
        X_CM = np.linalg.inv(X_MC[child])
        a_C = np.einsum("jab,jb->ja", X_CM[:, :3, :3], axis[child])
        o_C = X_CM[:, :3, 3]
        self._child = child
        self._screw_C_swapped = np.concatenate(
            (np.cross(o_C, a_C), a_C), axis=1
        )[:, :, None]
        # Mask of the columns seen by body k: S_i x S_j needs joint j
        # carrying k and joint i carrying j's child (i = j gives zero);
        # S_j needs j carrying k; gravity always.
        carries = D[:, child].reshape(n * n)
        self._mask = np.concatenate(
            (carries * np.tile(D.T, (1, n)), D.T, np.ones((nb, 1))), axis=1
        )[:, None, :]
        gravity = np.zeros((6, 1))
        gravity[3:, 0] = -np.asarray(plant.gravity_field().gravity_vector())
        self._minus_g = gravity
        self._K = _feature_map()
        self._q_key = None

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_bodies(self) -> int:
        return self._nb

    def _kinematics(self, q: np.ndarray) -> None:
        """Caches, for q, Z (``Z[k]``, 6 x n per body) and the matrix
        ``[T | Z | X_k [0; -g]]`` of the body accelerations."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        if key == self._q_key:
            return
        n, nb = self._n, self._nb
        angle = q[self._q_index]
        coefficients = _OFFSET + _SCALE * np.sin(angle[:, None] + _PHASE)
        X = np.matmul(coefficients[:, None, :], self._local_basis)
        X = X.reshape(nb + 1, 6, 6)
        for ancestor in self._jumps:
            X = np.matmul(X, X[ancestor])
        X = X[:nb]
        # Joint screws about the world origin, S_j = X_{W <- C} S_j^C,
        # and the products S_i x S_j = crm(S_i) S_j.
        S_swapped = np.matmul(
            X[self._child].transpose(0, 2, 1), self._screw_C_swapped
        )
        S = S_swapped[:, _SWAP, 0]
        C = np.matmul(np.dot(S, _CRM).reshape(n, 6, 6), S.T)
        # Columns [S_i x S_j | S_j | [0; -g]], about the world origin,
        # seen by each body (masked: T, Z and the gravity acceleration of
        # the docstring).
        columns = np.concatenate(
            (C.transpose(1, 0, 2).reshape(6, n * n), S.T, self._minus_g),
            axis=1,
        )
        seen = np.matmul(X, columns)
        seen *= self._mask
        self._accel = seen.reshape(6 * nb, -1)
        Z = seen[:, :, n * n : n * n + n]
        self._Z_w = Z[:, :3]
        self._Z_columns = Z.transpose(0, 2, 1)
        self._q_key = key

    def _rigid(self, *, qq, qddot, gravity, out) -> None:
        """Writes sum_p sign_p Y_ID(q, qdot_p, qddot_p, gravity_p) at the
        cached q into out (n x 10 nb), given qq = sum_p sign_p qdot_p
        qdot_p^T, qddot = sum_p sign_p qddot_p and gravity = sum_p
        sign_p gravity_p (0 or 1)."""
        nb = self._nb
        x = np.concatenate((qq.ravel(), qddot, (gravity,)))
        features = np.empty((nb, 24))
        # [wdot; a'] = sum_p sign_p (T qdot_p qdot_p + Z qddot_p + gravity).
        features[:, :6] = np.dot(self._accel, x).reshape(nb, 6)
        # w V^T = sum_p sign_p (Z_w qdot_p) (Z qdot_p)^T.
        wV = np.matmul(np.matmul(self._Z_w, qq), self._Z_columns)
        features[:, 6:] = wV.reshape(nb, 18)
        W = np.dot(features, self._K).reshape(nb, 6, PARAMETERS_PER_BODY)
        # Splitting the last axis of out makes a view, never a copy.
        blocks = out.reshape(self._n, nb, PARAMETERS_PER_BODY)
        np.matmul(self._Z_columns, W, out=blocks.transpose(1, 0, 2))

    def calc_inverse_dynamics(
        self,
        *,
        q: np.ndarray,
        v: np.ndarray,
        vdot: np.ndarray,
        gravity: bool = True,
    ) -> np.ndarray:
        """Returns Y_ID (n x 10 nb): Y_ID phi = M vdot + c(q, v) (+ g).

        One Newton-Euler pass: the rigid part of P2 eq. (16) with
        qddot = vdot, gravity included unless ``gravity`` is False.
        """
        self._kinematics(q)
        v = np.asarray(v, dtype=float)
        out = np.empty((self._n, PARAMETERS_PER_BODY * self._nb))
        self._rigid(
            qq=np.outer(v, v),
            qddot=np.asarray(vdot, dtype=float),
            gravity=1.0 if gravity else 0.0,
            out=out,
        )
        return out

    def calc(
        self,
        *,
        q: np.ndarray,
        v: np.ndarray,
        v_r: np.ndarray,
        vdot_r: np.ndarray,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Returns the rigid columns of Y_r (P2 eq. 17), n x 10 nb:
        ``M vdot_r + C(q, v) v_r + g`` with the Christoffel C, by
        polarization (module docstring): both passes in one evaluation,
        on the kinematics of q computed once.

        Args:
            out: an n x 10 nb array (e.g. a column block of a larger
                one) to write the result into; default a new array.
        """
        self._kinematics(q)
        qdot = np.dot(_HALF_SUM_DIFFERENCE, (v, v_r))
        qq = np.dot(qdot.T * _PLUS_MINUS, qdot)
        shape = (self._n, PARAMETERS_PER_BODY * self._nb)
        if out is None:
            out = np.empty(shape)
        elif out.shape != shape:
            raise ValueError(f"out has shape {out.shape}; expected {shape}")
        self._rigid(qq=qq, qddot=vdot_r, gravity=1.0, out=out)
        return out


def _static_pose(plant: MultibodyPlant, body: RigidBody) -> np.ndarray:
    """X_WB of a body welded (through welds only) to the world."""
    X = np.eye(4)
    while body.index() != plant.world_body().index():
        joint = _inboard_joint(plant, body)
        if joint.type_name() != "weld":
            raise ValueError(
                f"body {body.name()} carries the arm but is moved by joint "
                f"{joint.name()}, which is not one of the arm's joints"
            )
        X_PC = (
            _pose(joint.frame_on_parent())
            @ joint.X_FM().GetAsMatrix4()
            @ np.linalg.inv(_pose(joint.frame_on_child()))
        )
        X = X_PC @ X
        body = joint.parent_body()
    return X


def _check_tree(parent: np.ndarray) -> None:
    """Raises unless following parents (slot len: world) ends at the
    world from every body."""
    nb = len(parent)
    for k in range(nb):
        b, steps = k, 0
        while b != nb:
            b = parent[b]
            steps += 1
            if steps > nb:
                raise ValueError("the bodies' parents form a loop")
