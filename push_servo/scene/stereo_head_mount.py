"""The stereo head's mount: a SceneGraph frame that may move during a run.

P2 (sec. III-F) changes the stereo head's pose at t = 4 s and t = 7 s and
does not tell the controller. The cameras are therefore attached to a
SceneGraph frame ``stereo_head`` whose pose comes from this system, a
geometry source that steps through a schedule of poses.
"""

import numpy as np
from pydrake.common.value import Value
from pydrake.geometry import (
    Box,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    IllustrationProperties,
    Rgba,
    SceneGraph,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import LeafSystem

from push_servo.scene.scenario import HeadMove


def head_pose_schedule(
    *, X_WH0: RigidTransform, moves: list[HeadMove]
) -> list[tuple[float, RigidTransform]]:
    """The head poses (from time, X_WH), starting with (0, X_WH0).

    Each move turns the head by ``rotation_deg`` (roll, pitch, yaw about
    the head's own axes) and shifts it by ``translation`` (world frame).
    Moves compose in time order.
    """
    schedule = [(0.0, X_WH0)]
    for move in sorted(moves, key=lambda m: m.time):
        if move.time <= 0:
            raise ValueError(f"a head move must come after t = 0: {move}")
        _, X_prev = schedule[-1]
        R = (
            X_prev.rotation()
            @ RollPitchYaw(np.deg2rad(move.rotation_deg)).ToRotationMatrix()
        )
        p = X_prev.translation() + np.asarray(move.translation, float)
        schedule.append((move.time, RigidTransform(R, p)))
    return schedule


def pose_at(
    *, schedule: list[tuple[float, RigidTransform]], t: float
) -> RigidTransform:
    """The pose in force at time ``t``."""
    X = schedule[0][1]
    for t_i, X_i in schedule:
        if t >= t_i:
            X = X_i
    return X


class StereoHeadMount(LeafSystem):
    """Publishes the true pose of the ``stereo_head`` frame to SceneGraph.

    The head frame H is the left camera's frame (Drake camera convention:
    +z optical axis, +x right, +y down). The pose steps through a schedule
    (:func:`head_pose_schedule`). A small illustration-only box shows the
    head in Meshcat; the cameras do not see it.

    .. pydrake_system::

        name: StereoHeadMount
        output_ports:
        - geometry_pose
        - X_WH

    ``X_WH`` is ground truth, for plots and scoring only.
    """

    def __init__(
        self,
        *,
        scene_graph: SceneGraph,
        schedule: list[tuple[float, RigidTransform]],
        baseline: float,
    ):
        super().__init__()
        self._schedule = schedule
        self.source_id = scene_graph.RegisterSource("stereo_head_mount")
        self.frame_id = scene_graph.RegisterFrame(
            self.source_id, GeometryFrame("stereo_head")
        )
        body = GeometryInstance(
            RigidTransform([baseline / 2, 0, -0.03]),
            Box(baseline + 0.08, 0.05, 0.05),
            "stereo_head_body",
        )
        properties = IllustrationProperties()
        properties.AddProperty("phong", "diffuse", Rgba(0.1, 0.1, 0.1, 1))
        body.set_illustration_properties(properties)
        scene_graph.RegisterGeometry(self.source_id, self.frame_id, body)
        # SceneGraph asks for the poses at every plant step: one
        # FramePoseVector per schedule entry, made here, not per step.
        self._poses = {}
        for _, X_WH in schedule:
            poses = FramePoseVector()
            poses.set_value(self.frame_id, X_WH)
            self._poses[id(X_WH)] = poses
        # The outputs depend on time only, and on nothing for a head that
        # never moves: then Drake computes them once, not at every step.
        timed = {
            self.time_ticket() if len(schedule) > 1 else self.nothing_ticket()
        }
        self.DeclareAbstractOutputPort(
            "geometry_pose",
            lambda: Value(FramePoseVector()),
            self._calc_geometry_pose,
            prerequisites_of_calc=timed,
        )
        self.DeclareAbstractOutputPort(
            "X_WH",
            lambda: Value(RigidTransform()),
            self._calc_X_WH,
            prerequisites_of_calc=timed,
        )

    def _calc_geometry_pose(self, context, output):
        X_WH = pose_at(schedule=self._schedule, t=context.get_time())
        output.set_value(self._poses[id(X_WH)])

    def _calc_X_WH(self, context, output):
        output.set_value(pose_at(schedule=self._schedule, t=context.get_time()))
