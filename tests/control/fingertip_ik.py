"""Tool-down inverse kinematics for the tests of the tools' lean and the
arms' clearance."""

import math

import numpy as np
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from push_servo.scene.arm_ik import Q_SEED


def fingertip_ik(*, plant, p_BF, axis_B):
    """Joint positions with the fingertip at ``p_BF`` and the tool axis
    within 1 deg of ``axis_B`` (the arm's base frame)."""
    tip = plant.GetFrameByName("fingertip")
    ik = InverseKinematics(plant, with_joint_limits=True)
    ik.AddPositionConstraint(
        tip, [0, 0, 0], plant.world_frame(), p_BF - 1e-4, p_BF + 1e-4
    )
    ik.AddAngleBetweenVectorsConstraint(
        plant.GetFrameByName("tool_body"),
        [0, 0, 1],
        plant.world_frame(),
        axis_B,
        0.0,
        math.radians(1.0),
    )
    seed = Q_SEED.copy()
    seed[0] = math.atan2(p_BF[1], p_BF[0])
    ik.get_mutable_prog().AddQuadraticErrorCost(0.01 * np.eye(7), seed, ik.q())
    ik.get_mutable_prog().SetInitialGuess(ik.q(), seed)
    result = Solve(ik.prog())
    assert result.is_success()
    return result.GetSolution(ik.q())
