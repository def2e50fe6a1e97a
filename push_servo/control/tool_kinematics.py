"""The tool point by the arm's own forward kinematics.

P2's online rotation estimate (eq. 15) pairs the tool point seen by the
stereo head with the same point computed by the robot from its joint
positions. This system does the robot's half, from the controller's nominal
arm model (``MakeArmControlPlant``: its world is the arm's base frame).
"""

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem


def tool_point_in_base(
    *, plant: MultibodyPlant, context, q: np.ndarray, frame_name: str
) -> np.ndarray:
    """p_BT: the origin of ``frame_name`` in the arm base frame at ``q``."""
    plant.SetPositions(context, q)
    return plant.CalcPointsPositions(
        context,
        plant.GetFrameByName(frame_name),
        [0, 0, 0],
        plant.world_frame(),
    ).ravel()


class ToolPointKinematics(LeafSystem):
    """Forward kinematics of the tool point T in the arm's base frame B.

    .. pydrake_system::

        name: ToolPointKinematics
        input_ports:
        - arm_state
        output_ports:
        - p_BT

    ``arm_state`` is (q, qdot) of the arm; ``p_BT`` is the point in metres.
    """

    def __init__(self, *, plant: MultibodyPlant, frame_name: str = "marker"):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._frame_name = frame_name
        n = plant.num_positions()
        self._n = n
        self.DeclareVectorInputPort("arm_state", n + plant.num_velocities())
        self.DeclareVectorOutputPort("p_BT", 3, self._calc)

    def _calc(self, context, output):
        x = self.get_input_port().Eval(context)
        output.SetFromVector(
            tool_point_in_base(
                plant=self._plant,
                context=self._context,
                q=x[: self._n],
                frame_name=self._frame_name,
            )
        )
