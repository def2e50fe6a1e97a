"""Arms for the control tests: the project's iiwa14 and a small chain.

A plain module (not conftest) so that test modules can import it by a
name no other test folder uses."""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    JacobianWrtVariable,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
    WeldJoint,
)

from push_servo.scene.parsing import MakeParser

IIWA_URL = "package://push_servo/iiwa14/iiwa14.sdf"


def add_iiwa(*, plant: MultibodyPlant):
    """Adds the iiwa14 with iiwa_link_0 welded to the world."""
    (instance,) = MakeParser(plant=plant).AddModels(url=IIWA_URL)
    plant.WeldFrames(
        plant.world_frame(), plant.GetFrameByName("iiwa_link_0", instance)
    )
    return instance


def add_chain(*, plant: MultibodyPlant):
    """Adds a 4-joint serial chain with skewed axes, joint damping, rotor
    inertia and gear ratios, plus a tool body (another model instance)
    welded to its last link, and, before it, a free body that the arm
    must ignore. Returns (chain instance, the true link inertias)."""
    other = plant.AddModelInstance("other")
    plant.AddRigidBody(
        "free_box", other, SpatialInertia.SolidBoxWithMass(2.0, 0.2, 0.3, 0.1)
    )
    instance = plant.AddModelInstance("chain")
    axes = [[0, 0, 1], [0, 1, 0], [1, 0, 1], [0, 1, 0.3]]
    offsets = [[0, 0, 0.1], [0.05, 0, 0.3], [0, 0.02, 0.25], [0.1, 0, 0.2]]
    rpys = [[0, 0, 0], [0.2, 0, 0.1], [0, -0.3, 0], [0.1, 0.2, 0.3]]
    rng = np.random.default_rng(7)
    parent = plant.world_body()
    inertias = []
    for i in range(4):
        mass = 1.0 + i
        p_com = rng.uniform(-0.1, 0.1, 3)
        I_cm = RotationalInertia(
            0.02 + 0.01 * i, 0.03, 0.025, 0.001, -0.002, 0.0
        )
        M = SpatialInertia.MakeFromCentralInertia(mass, p_com, I_cm)
        inertias.append(M)
        body = plant.AddRigidBody(f"link_{i}", instance, M)
        X_PJ = RigidTransform(RollPitchYaw(rpys[i]), offsets[i])
        frame = plant.AddFrame(
            FixedOffsetFrame(f"joint_{i}_parent", parent.body_frame(), X_PJ)
        )
        axis = np.array(axes[i], dtype=float)
        joint = plant.AddJoint(
            RevoluteJoint(
                f"joint_{i}",
                frame,
                body.body_frame(),
                axis / np.linalg.norm(axis),
                damping=0.3 + 0.1 * i,
            )
        )
        actuator = plant.AddJointActuator(f"motor_{i}", joint, 50.0)
        actuator.set_default_rotor_inertia(1e-4 * (i + 1))
        actuator.set_default_gear_ratio(30.0 + 10 * i)
        parent = body
    tool_instance = plant.AddModelInstance("tool")
    tool = plant.AddRigidBody(
        "tool",
        tool_instance,
        SpatialInertia.SolidCylinderWithMass(0.3, 0.01, 0.3, [0, 0, 1]),
    )
    plant.AddJoint(
        WeldJoint(
            "tool_weld",
            parent.body_frame(),
            tool.body_frame(),
            RigidTransform([0.0, 0.0, 0.05]),
        )
    )
    return instance, inertias


P_FT = np.array([0.0, 0.0, 0.225])
"""The tool point T in the iiwa's flange frame F (the tests' tool)."""


def tool_kinematics(plant, instance, q, p_FT=P_FT):
    """(J, J_w, R_WF, -g) of the iiwa's tool point at q: the translational
    Jacobian of T, the angular one of F, F's orientation and the gravity
    torques."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, instance, q)
    F = plant.GetFrameByName("iiwa_flange", instance)
    W = plant.world_frame()
    J = plant.CalcJacobianTranslationalVelocity(
        context, JacobianWrtVariable.kV, F, p_FT, W, W
    )
    J_w = plant.CalcJacobianAngularVelocity(
        context, JacobianWrtVariable.kV, F, W, W
    )
    R_WF = F.CalcRotationMatrixInWorld(context).matrix()
    g = -plant.CalcGravityGeneralizedForces(context)
    return J, J_w, R_WF, g
