"""An occluder: a grey panel that hides the scene from the stereo head.

P2 sec. V: when the target is occluded the robot stops until it is seen
again. A scenario can put this panel ``distance`` metres in front of the
head during a time window; outside it the panel is parked out of view.
"""

import numpy as np
from pydrake.common.value import Value
from pydrake.geometry import (
    Box,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    IllustrationProperties,
    PerceptionProperties,
    Rgba,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from push_servo.scene.scenario import OccluderConfig

PARKED = RigidTransform([0.0, 0.0, -10.0])


class Occluder(LeafSystem):
    """Moves a grey panel in front of the head during [start, stop).

    .. pydrake_system::

        name: Occluder
        input_ports:
        - X_WH
        output_ports:
        - geometry_pose
    """

    def __init__(self, *, scene_graph: SceneGraph, config: OccluderConfig):
        super().__init__()
        self._config = config
        self.source_id = scene_graph.RegisterSource("occluder")
        self.frame_id = scene_graph.RegisterFrame(
            self.source_id, GeometryFrame("occluder")
        )
        w, h = config.size
        panel = GeometryInstance(RigidTransform(), Box(w, h, 0.01), "panel")
        grey = Rgba(0.5, 0.5, 0.5, 1.0)
        illustration = IllustrationProperties()
        illustration.AddProperty("phong", "diffuse", grey)
        panel.set_illustration_properties(illustration)
        perception = PerceptionProperties()
        perception.AddProperty("phong", "diffuse", grey)
        panel.set_perception_properties(perception)
        scene_graph.RegisterGeometry(self.source_id, self.frame_id, panel)
        self.DeclareAbstractInputPort("X_WH", Value(RigidTransform()))
        self.DeclareAbstractOutputPort(
            "geometry_pose", lambda: Value(FramePoseVector()), self._calc
        )

    def active(self, t: float) -> bool:
        return self._config.start <= t < self._config.stop

    def _calc(self, context, output):
        poses = FramePoseVector()
        if self.active(context.get_time()):
            X_WH = self.get_input_port().Eval(context)
            X = X_WH @ RigidTransform(
                np.array([0.075, 0.0, self._config.distance])
            )
        else:
            X = PARKED
        poses.set_value(self.frame_id, X)
        output.set_value(poses)
