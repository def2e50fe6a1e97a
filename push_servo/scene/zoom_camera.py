"""``ZoomCamera``: a colour camera whose focal length changes during a run.

P1's Kuka platform has a motorised zoom (focal length 5 to 45 mm). Drake's
``RgbdSensor`` has fixed intrinsics, so this system renders the colour
image itself, through ``QueryObject.RenderColorImage``, with the intrinsics
of the moment: the focal lengths of ``camera`` scaled by ``zoom_scale(t)``
about the fixed principal point. The controller is not told.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import ColorRenderCamera, QueryObject, RenderCameraCore
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import CameraConfig, CameraInfo, ImageRgba8U

from push_servo.scene.scenario import ZoomStep


def zoom_scale(*, zooms: list[ZoomStep], t: float) -> float:
    """The focal-length scale at time ``t`` (1 before the first step)."""
    scale = 1.0
    for step in sorted(zooms, key=lambda z: z.time):
        if t <= step.time:
            break
        s = 1.0 if step.duration <= 0.0 else (t - step.time) / step.duration
        scale += min(s, 1.0) * (step.focal_scale - scale)
    return scale


def zoomed_intrinsics(*, info: CameraInfo, scale: float) -> CameraInfo:
    """``info`` with both focal lengths times ``scale``, same centre."""
    return CameraInfo(
        width=info.width(),
        height=info.height(),
        focal_x=info.focal_x() * scale,
        focal_y=info.focal_y() * scale,
        center_x=info.center_x(),
        center_y=info.center_y(),
    )


class ZoomCamera(LeafSystem):
    """Renders a colour image with a zoom schedule (module docstring).

    .. pydrake_system::

        name: ZoomCamera
        input_ports:
        - query_object
        output_ports:
        - color_image
    """

    def __init__(
        self,
        *,
        parent_id,
        X_PB: RigidTransform,
        camera: CameraConfig,
        zooms: list[ZoomStep],
    ):
        super().__init__()
        color, _ = camera.MakeCameras()
        self._core = color.core()
        self._parent = parent_id
        self._X_PB = X_PB
        self._zooms = list(zooms)
        self._query = self.DeclareAbstractInputPort(
            "query_object", AbstractValue.Make(QueryObject())
        )
        self.DeclareAbstractOutputPort(
            "color_image",
            lambda: AbstractValue.Make(
                ImageRgba8U(camera.width, camera.height)
            ),
            self._calc,
        )

    def camera_at(self, t: float) -> ColorRenderCamera:
        """The render camera with the intrinsics of time ``t``."""
        core = self._core
        info = zoomed_intrinsics(
            info=core.intrinsics(),
            scale=zoom_scale(zooms=self._zooms, t=t),
        )
        return ColorRenderCamera(
            RenderCameraCore(
                core.renderer_name(),
                info,
                core.clipping(),
                core.sensor_pose_in_camera_body(),
            ),
            False,
        )

    def _calc(self, context, output):
        query = self._query.Eval(context)
        image = query.RenderColorImage(
            self.camera_at(context.get_time()), self._parent, self._X_PB
        )
        output.set_value(image)


def focal_scales(*, zooms: list[ZoomStep], times) -> np.ndarray:
    """``zoom_scale`` at each of ``times`` (for plots and reports)."""
    return np.array([zoom_scale(zooms=zooms, t=t) for t in times])
