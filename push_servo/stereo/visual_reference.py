"""A desired tool path seen through the stereo head, as a visual target.

P2 defines the task in the 3-D visual space: X_sd(t) is the desired path
as the stereo head sees it. To reproduce P2 sec. III-F we take a desired
task-space path p_Wd(t), project it through the simulated (true) cameras,
as a teacher who shows the target in the images would, and map those
pixels into the visual space with the controller's own nominal model. When
the head moves, the same path gives other pixels: the target moves in the
images, as it would on a real bench. The controller never sees p_Wd.
"""

from collections.abc import Callable

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from push_servo.stereo.rig import StereoRig
from push_servo.stereo.triangulation import triangulate_points
from push_servo.stereo.visual_space import (
    VirtualCameras,
    to_visual_frame,
    visual_position,
)


def project_pinhole(
    *, K: np.ndarray, X_WC: RigidTransform, p_WQ: np.ndarray
) -> np.ndarray:
    """The pixel (u, v) of a world point in a pinhole camera at X_WC."""
    p_CQ = X_WC.inverse() @ np.asarray(p_WQ, float)
    uvw = K @ p_CQ
    return uvw[:2] / uvw[2]


def visual_target(
    *,
    p_WQ: np.ndarray,
    X_WL: RigidTransform,
    X_LR: RigidTransform,
    K_true: np.ndarray,
    rig: StereoRig,
    cameras: VirtualCameras,
) -> np.ndarray:
    """X_s of a world point: true projections, nominal reconstruction."""
    uv_l = project_pinhole(K=K_true, X_WC=X_WL, p_WQ=p_WQ)
    uv_r = project_pinhole(K=K_true, X_WC=X_WL @ X_LR, p_WQ=p_WQ)
    p_ClQ = triangulate_points(rig=rig, uv_l=uv_l, uv_r=uv_r)
    return visual_position(
        cameras=cameras, p_VQ=to_visual_frame(cameras=cameras, p_ClQ=p_ClQ)
    )


def circle_path(
    *, centre: np.ndarray, radius: float, omega: float
) -> Callable[[float], np.ndarray]:
    """P2's horizontal circle: centre + radius (sin wt, cos wt, 0)."""
    centre = np.asarray(centre, float)

    def p_Wd(t: float) -> np.ndarray:
        return centre + radius * np.array(
            [np.sin(omega * t), np.cos(omega * t), 0.0]
        )

    return p_Wd


class DesiredVisualTrajectory(LeafSystem):
    """X_sd and Xdot_sd of a desired task-space path (see module docs).

    .. pydrake_system::

        name: DesiredVisualTrajectory
        input_ports:
        - X_WH
        output_ports:
        - X_sd
        - Xdot_sd
        - p_Wd

    ``X_WH`` is the true head pose (the left camera's frame), so that the
    target is what the cameras show. ``p_Wd`` is the task-space path, for
    scoring only. ``Xdot_sd`` is a central difference in time at the
    current head pose.
    """

    def __init__(
        self,
        *,
        path: Callable[[float], np.ndarray],
        X_LR: RigidTransform,
        K_true: np.ndarray,
        rig: StereoRig,
        cameras: VirtualCameras,
        dt: float = 1e-4,
    ):
        super().__init__()
        self._path = path
        self._args = dict(X_LR=X_LR, K_true=K_true, rig=rig, cameras=cameras)
        self._dt = dt
        self.DeclareAbstractInputPort("X_WH", Value(RigidTransform()))
        self.DeclareVectorOutputPort("X_sd", 3, self._calc_X_sd)
        self.DeclareVectorOutputPort("Xdot_sd", 3, self._calc_Xdot_sd)
        self.DeclareVectorOutputPort("p_Wd", 3, self._calc_p_Wd)

    def _target(self, context, t):
        X_WL = self.get_input_port().Eval(context)
        return visual_target(p_WQ=self._path(t), X_WL=X_WL, **self._args)

    def _calc_X_sd(self, context, output):
        output.SetFromVector(self._target(context, context.get_time()))

    def _calc_Xdot_sd(self, context, output):
        t, h = context.get_time(), self._dt
        output.SetFromVector(
            (self._target(context, t + h) - self._target(context, t - h))
            / (2 * h)
        )

    def _calc_p_Wd(self, context, output):
        output.SetFromVector(self._path(context.get_time()))
