"""When the feature systems sample their image, and how they read it.

``BoxFeatures`` and ``ToolFeatures`` run OpenCV once per camera frame, in a
periodic discrete update that stores the detection in discrete state; their
outputs are that state. The plant steps at 1 kHz and the cameras come at
25 Hz, so re-running the detection in an output calculation (at every
evaluation) would be far too slow, and an output cache keyed on the input
image would still recompute whenever the image object is re-evaluated.

Phase. Give the update the camera's period and the time at which the
camera's image appears at its output:

* a synchronous camera (``RgbdSensor`` followed by a ``ZeroOrderHold``, the
  scene's choice when ``output_delay`` is zero) shows the image sampled at
  t_k from t_k on: offset 0 (the hold's own offset);
* an ``RgbdSensorAsync`` (``output_delay`` > 0) shows the image captured at
  t_k = capture_offset + k / fps from t_k + output_delay on: offset
  capture_offset + output_delay.

Both cameras latch their image with an unrestricted-update event, and
Drake's ``Simulator`` applies all unrestricted updates of an event time
before the discrete updates of that time, so the feature update at the
same time sees the new image, with no frame of delay (tested in
``tests/perception/test_perception_systems.py``).
:func:`camera_sampling` returns the (period, offset) pair for a
``CameraConfig``; timing is not calibration, so the controller may use it.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, InputPort
from pydrake.systems.sensors import CameraConfig

from push_servo.images import as_rgb

DEFAULT_PERIOD = 1.0 / 25.0


def camera_sampling(*, camera: CameraConfig) -> tuple[float, float]:
    """(period, offset) of a feature update that sees each new frame of a
    camera made from ``camera`` (see the module docstring)."""
    period = 1.0 / camera.fps
    if camera.output_delay > 0:
        return period, camera.capture_offset + camera.output_delay
    return period, 0.0


def image_rgb(*, port: InputPort, context: Context) -> np.ndarray | None:
    """The (H, W, 3) uint8 RGB array of an ``ImageRgba8U`` input, or None
    when the port is not connected or the image is empty."""
    if not port.HasValue(context):
        return None
    image = port.Eval(context)
    if image.width() == 0 or image.height() == 0:
        return None
    return as_rgb(np.asarray(image.data))
