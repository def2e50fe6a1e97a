"""``BoxFeatures``: the box top's ordered corners and centroid from an image.

The system wraps :func:`push_servo.perception.box_detection.detect_box_top`
(the OpenCV maths, a plain function) in a ``LeafSystem`` that runs it once
per camera frame. See :mod:`push_servo.perception.sampling` for how the
update is timed against the camera.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from push_servo.perception.box_detection import (
    NUM_CORNERS,
    BoxDetectionParams,
    box_search_window,
    detect_box_top,
)
from push_servo.perception.roi import DEFAULT_MOTION_PX, EMPTY_BOUNDS
from push_servo.perception.sampling import DEFAULT_PERIOD, image_rgb


class BoxFeatures(LeafSystem):
    """Detects the box's top face in each camera frame.

    .. pydrake_system::

        name: BoxFeatures
        input_ports:
        - image
        output_ports:
        - corners
        - centroid
        - valid

    ``image`` is an ``ImageRgba8U``. ``corners`` (8) are the pixels
    u0 v0 u1 v1 u2 v2 u3 v3 of the top-face corners in the object-fixed
    order (corner 0 at the magenta patch, then counter-clockwise seen from
    above, as in ``models/box/box.sdf``); ``centroid`` (2) is the image of
    the face centre (the intersection of the diagonals); ``valid`` (1) is
    1.0 when the latest frame gave a detection, else 0.0. Pixel
    coordinates put the centre of pixel (0, 0) at (0, 0), as Drake's
    ``CameraInfo`` and OpenCV do.

    Timing: a periodic discrete update (``period``, ``offset``) runs the
    detection once on the image at the input and stores it in the state;
    the outputs are the state, so evaluating them (at every 1 ms step of
    the plant) costs nothing. Use the camera's rate and the time its image
    appears; :mod:`push_servo.perception.sampling` explains why the update
    then sees the fresh image, with no frame of delay.

    Hold: when a frame gives no valid detection (box hidden, out of view,
    no image connected or an empty image), ``valid`` becomes 0.0 and
    ``corners`` and ``centroid`` keep the last valid detection (zeros
    before the first one). They are always finite.

    Search window: the state also keeps the pixel bounds of the last
    valid detection (``BoxDetection.bounds``; empty after an invalid
    frame), and the next frame is searched in a window around them,
    grown by ``max_motion_px`` (the largest image motion between frames
    allowed for) and the detector's own reach
    (:func:`box_detection.box_search_window`). The detector falls back
    to the full frame when the window's result is invalid or may have
    been cut by the window, so the outputs are the full frame's (see
    :func:`box_detection.detect_box_top` for the one exception).
    ``max_motion_px`` None searches every frame whole.

    The method is in :mod:`push_servo.perception.box_detection`; it needs
    no camera model (the controller is uncalibrated).
    """

    def __init__(
        self,
        *,
        period: float = DEFAULT_PERIOD,
        offset: float = 0.0,
        params: BoxDetectionParams | None = None,
        max_motion_px: int | None = DEFAULT_MOTION_PX,
    ):
        super().__init__()
        self._params = BoxDetectionParams() if params is None else params
        self._max_motion_px = max_motion_px
        self.DeclareAbstractInputPort("image", Value(ImageRgba8U()))
        self._corners = self.DeclareDiscreteState(2 * NUM_CORNERS)
        self._centroid = self.DeclareDiscreteState(2)
        self._valid = self.DeclareDiscreteState(1)
        self._bounds = self.DeclareDiscreteState(EMPTY_BOUNDS)
        self.DeclareStateOutputPort("corners", self._corners)
        self.DeclareStateOutputPort("centroid", self._centroid)
        self.DeclareStateOutputPort("valid", self._valid)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=offset, update=self._update
        )

    @property
    def params(self) -> BoxDetectionParams:
        return self._params

    @property
    def max_motion_px(self) -> int | None:
        return self._max_motion_px

    def bounds_state_index(self) -> int:
        """The discrete state group of the search bounds (x0, y0, x1, y1)."""
        return self._bounds

    def _window(self, *, context, rgb):
        """The search window of this frame, or None (the full frame)."""
        if self._max_motion_px is None:
            return None
        return box_search_window(
            bounds=context.get_discrete_state(self._bounds).get_value(),
            motion_px=self._max_motion_px,
            image_size=(rgb.shape[1], rgb.shape[0]),
            params=self._params,
        )

    def _update(self, context, discrete_state) -> EventStatus:
        rgb = image_rgb(port=self.get_input_port(), context=context)
        if rgb is None:
            detection = None
        else:
            detection = detect_box_top(
                rgb=rgb,
                params=self._params,
                roi=self._window(context=context, rgb=rgb),
            )
        if detection is None or not detection.valid:
            discrete_state.get_mutable_vector(self._valid).SetAtIndex(0, 0.0)
            discrete_state.get_mutable_vector(self._bounds).SetFromVector(
                EMPTY_BOUNDS
            )
            return EventStatus.Succeeded()
        discrete_state.get_mutable_vector(self._corners).SetFromVector(
            detection.corners.ravel()
        )
        discrete_state.get_mutable_vector(self._centroid).SetFromVector(
            detection.centroid
        )
        discrete_state.get_mutable_vector(self._valid).SetAtIndex(0, 1.0)
        discrete_state.get_mutable_vector(self._bounds).SetFromVector(
            np.asarray(detection.bounds, float)
        )
        return EventStatus.Succeeded()


def corners_from_output(*, corners: np.ndarray) -> np.ndarray:
    """The (4, 2) corner array of the 8-vector ``corners`` output."""
    return np.asarray(corners, float).reshape(NUM_CORNERS, 2)
