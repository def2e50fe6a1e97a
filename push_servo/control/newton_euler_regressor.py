"""Recursive Newton-Euler regressor of an arm (P2 eq. 16-17) (compiled).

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

Implementation. With spatial vectors [angular; linear] and X_k the motion
transform from the world origin to (Bo_k, B_k), each joint's X_{C <- P}(q)
is linear in (1, sin q, 1 - cos q); the three fixed matrices of each body,
its joint's screw and the chain are formed here once, and one evaluation
(both polarization passes, the kinematics of q shared) is the compiled
loop ``newton_euler_kernel.rigid_regressor``: the forward recursion of
the bodies' velocities and accelerations, the body regressors of both
passes summed with their signs, and the torque rows projected on the
joints' screws.

Supported: revolute joints of the arm and weld joints (bodies welded to
the arm, e.g. a tool on the flange, are zero-dof links, and bodies welded
to the world are folded into their children's fixed frames). Anything
else raises ValueError.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody

from push_servo.control.newton_euler_kernel import (
    arm_regressor,
    rigid_regressor,
)

PARAMETERS_PER_BODY = 10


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
        self._n, self._nb = n, nb
        # X_{C <- P}(q) = X_{C <- M} X_{M <- F}(q) X_{F <- P}, with X_{M <-
        # F} = diag(R_FM^T, R_FM^T) and R_FM^T = I - sin q [u]x + (1 -
        # cos q) [u]x^2: three fixed matrices with coefficients (1, sin q,
        # 1 - cos q) (a weld: X_{C <- P}, 0, 0).
        basis = np.zeros((nb, 3, 6, 6))
        # Each joint's screw in its child C about Bo_C, [a; o x a] (axis
        # a, o the origin of M).
        screw = np.zeros((nb, 6))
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
            X_CM = np.linalg.inv(X_MC[k])
            a_C = X_CM[:3, :3] @ axis[k]
            screw[k, :3] = a_C
            screw[k, 3:] = np.cross(X_CM[:3, 3], a_C)
        minus_g = np.zeros(6)
        minus_g[3:] = -np.asarray(plant.gravity_field().gravity_vector())
        self._chain = (
            basis,
            joint_of.astype(np.int64),
            parent.astype(np.int64),
            _parents_first(parent).astype(np.int64),
            screw,
            D,
        )
        self._minus_g = minus_g
        self._signs = np.array([1.0, -1.0])
        self._gravity = np.array([1.0, 0.0])

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_bodies(self) -> int:
        return self._nb

    def _evaluate(self, *, q, qdot, qddot, gravity, signs, out) -> None:
        """Writes sum_p signs[p] Y_ID(q, qdot[p], qddot[p], gravity[p])
        into out (n x 10 nb, any layout)."""
        target = out if out.flags.c_contiguous else np.empty(out.shape)
        rigid_regressor(
            np.ascontiguousarray(q, dtype=float),
            qdot,
            qddot,
            gravity,
            signs,
            *self._chain,
            self._minus_g,
            target,
        )
        if target is not out:
            out[...] = target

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
        out = np.empty((self._n, PARAMETERS_PER_BODY * self._nb))
        self._evaluate(
            q=q,
            qdot=np.array([v], dtype=float),
            qddot=np.array([vdot], dtype=float),
            gravity=np.array([1.0 if gravity else 0.0]),
            signs=self._signs[:1],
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
        shape = (self._n, PARAMETERS_PER_BODY * self._nb)
        if out is None:
            out = np.empty(shape)
        elif out.shape != shape:
            raise ValueError(f"out has shape {out.shape}; expected {shape}")
        v = np.asarray(v, dtype=float)
        v_r = np.asarray(v_r, dtype=float)
        qddot = np.zeros((2, self._n))
        qddot[0] = vdot_r
        self._evaluate(
            q=q,
            qdot=np.array([0.5 * (v + v_r), 0.5 * (v - v_r)]),
            qddot=qddot,
            gravity=self._gravity,
            signs=self._signs,
            out=out,
        )
        return out

    def calc_with_joint_columns(
        self,
        *,
        q: np.ndarray,
        v: np.ndarray,
        v_r: np.ndarray,
        vdot_r: np.ndarray,
    ) -> np.ndarray:
        """Returns ``[calc(...) | diag(v_r) | diag(vdot_r)]`` (n x 10 nb
        + 2 n): Y_r of P2 eq. (17) with one viscous friction and one
        reflected rotor inertia column per joint (``regressor``'s theta
        layout), in one compiled evaluation."""
        n = self._n
        out = np.empty((n, PARAMETERS_PER_BODY * self._nb + 2 * n))
        arm_regressor(
            np.ascontiguousarray(q, dtype=float),
            np.ascontiguousarray(v, dtype=float),
            np.ascontiguousarray(v_r, dtype=float),
            np.ascontiguousarray(vdot_r, dtype=float),
            *self._chain,
            self._minus_g,
            out,
        )
        return out


def _parents_first(parent: np.ndarray) -> np.ndarray:
    """The body slots ordered by depth, so each comes after its parent
    (slot len(parent): the world)."""
    nb = len(parent)
    depth = np.zeros(nb, dtype=int)
    for k in range(nb):
        b = k
        while b != nb:
            b = parent[b]
            depth[k] += 1
    return np.argsort(depth, kind="stable")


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
