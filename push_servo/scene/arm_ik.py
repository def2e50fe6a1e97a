"""Inverse kinematics of one arm's fingertip, with the tool held vertical.

Used to place the arms (initial postures), to check which pushing positions
the arms reach, and by the planner. It works on the controller's own
nominal arm model (``MakeArmControlPlant``), never on ground truth of the
scene.
"""

import dataclasses as dc

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import Solve

# Elbow up, wrist bent so that the tool points down: a good seed posture.
Q_SEED = np.array([0.0, 0.7, 0.0, -1.5, 0.0, 0.95, 0.0])


@dc.dataclass
class IkResult:
    """The solution of :func:`solve_fingertip_ik`."""

    success: bool
    q: np.ndarray
    position_error: float
    tilt_deg: float


def solve_fingertip_ik(
    *,
    plant: MultibodyPlant,
    p_WF: np.ndarray,
    q_seed: np.ndarray | None = None,
    X_WBase: RigidTransform | None = None,
    position_tolerance: float = 1e-4,
    tilt_tolerance_deg: float = 1.0,
) -> IkResult:
    """Finds joint positions that put the fingertip at ``p_WF`` with the
    tool axis pointing down (within ``tilt_tolerance_deg``).

    Args:
        plant: a finalised single-arm plant from ``MakeArmControlPlant``.
            Its world frame is the arm's base frame B.
        p_WF: the fingertip position in the scene's world frame.
        q_seed: initial guess (defaults to an elbow-up posture).
        X_WBase: the arm base pose in the scene, used to express ``p_WF``
            in the arm's own frame (identity if None).
    """
    X_WBase = RigidTransform() if X_WBase is None else X_WBase
    p_BF = X_WBase.inverse() @ np.asarray(p_WF, float)
    tip = plant.GetFrameByName("fingertip")
    tool = plant.GetFrameByName("tool_body")
    ik = InverseKinematics(plant, with_joint_limits=True)
    tol = np.full(3, position_tolerance)
    ik.AddPositionConstraint(
        tip, [0, 0, 0], plant.world_frame(), p_BF - tol, p_BF + tol
    )
    ik.AddAngleBetweenVectorsConstraint(
        tool,
        [0, 0, 1],
        plant.world_frame(),
        X_WBase.rotation().inverse() @ np.array([0, 0, -1.0]),
        0.0,
        np.deg2rad(tilt_tolerance_deg),
    )
    q = ik.q()
    if q_seed is None:
        # Turn the seed posture's first joint towards the target.
        seed = Q_SEED.copy()
        seed[0] = np.arctan2(p_BF[1], p_BF[0])
    else:
        seed = np.asarray(q_seed, float)
    ik.get_mutable_prog().AddQuadraticErrorCost(
        0.01 * np.eye(len(seed)), seed, q
    )
    ik.get_mutable_prog().SetInitialGuess(q, seed)
    result = Solve(ik.prog())
    q_sol = result.GetSolution(q)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q_sol)
    X_BT = plant.CalcRelativeTransform(context, plant.world_frame(), tool)
    p_err = np.linalg.norm(
        plant.CalcPointsPositions(
            context, tip, [0, 0, 0], plant.world_frame()
        ).ravel()
        - p_BF
    )
    axis = X_BT.rotation().matrix()[:, 2]
    down = X_WBase.rotation().inverse() @ np.array([0, 0, -1.0])
    tilt = np.rad2deg(np.arccos(np.clip(axis @ down, -1, 1)))
    ok = (
        result.is_success()
        and p_err < 10 * position_tolerance
        and tilt < tilt_tolerance_deg + 0.1
    )
    return IkResult(success=ok, q=q_sol, position_error=p_err, tilt_deg=tilt)
