"""``ToolFeatures``: the image of each tool's marker from a camera image.

The system wraps :func:`push_servo.perception.tool_detection.detect_markers`
(a plain function) in a ``LeafSystem`` that runs it once per camera frame,
like ``BoxFeatures`` (see :mod:`push_servo.perception.sampling`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from push_servo.perception.roi import DEFAULT_MOTION_PX, EMPTY_BOUNDS
from push_servo.perception.sampling import DEFAULT_PERIOD, image_rgb
from push_servo.perception.tool_detection import (
    DEFAULT_MARKER_COLOURS,
    MarkerColour,
    MarkerDetectionParams,
    detect_markers,
    marker_search_window,
)

DEFAULT_ARM_NAMES = ("iiwa_left", "iiwa_right")


class ToolFeatures(LeafSystem):
    """Detects the tools' marker spheres in each camera frame.

    .. pydrake_system::

        name: ToolFeatures
        input_ports:
        - image
        output_ports:
        - iiwa_left_marker
        - iiwa_left_marker_valid
        - iiwa_right_marker
        - iiwa_right_marker_valid

    (the port names follow ``names``: ``{name}_marker`` and
    ``{name}_marker_valid`` for each). ``image`` is an ``ImageRgba8U``;
    ``{name}_marker`` (2) is the pixel (u, v) of the centre of that arm's
    marker, ``{name}_marker_valid`` (1) is 1.0 when the latest frame gave a
    detection, else 0.0. When a marker is not detected its position holds
    the last valid detection (zeros before the first one); it is always
    finite.

    ``colours`` maps each name to a :class:`MarkerColour`; by default the
    left arm's green and the right arm's blue (``models/tools``). The
    timing (``period``, ``offset``) is that of ``BoxFeatures``.

    Search windows: the state keeps, per marker, the pixel bounds of its
    last valid detection (``MarkerDetection.bounds``; empty after an
    invalid frame), and the next frame is searched for that marker in a
    window around them, grown by ``max_motion_px`` and the detector's
    own reach (:func:`tool_detection.marker_search_window`), with the
    full frame as the fallback, as in ``BoxFeatures``: the outputs are
    the full frame's (see :func:`tool_detection.detect_markers`).
    ``max_motion_px`` None searches every frame whole.
    """

    def __init__(
        self,
        *,
        names: Sequence[str] = DEFAULT_ARM_NAMES,
        colours: dict[str, MarkerColour] | None = None,
        period: float = DEFAULT_PERIOD,
        offset: float = 0.0,
        params: MarkerDetectionParams | None = None,
        max_motion_px: int | None = DEFAULT_MOTION_PX,
    ):
        super().__init__()
        colours = DEFAULT_MARKER_COLOURS if colours is None else colours
        missing = [name for name in names if name not in colours]
        if missing:
            raise ValueError(f"no marker colour for {missing}")
        self._names = tuple(names)
        self._colours = {name: colours[name] for name in self._names}
        self._params = MarkerDetectionParams() if params is None else params
        self._max_motion_px = max_motion_px
        self.DeclareAbstractInputPort("image", Value(ImageRgba8U()))
        self._marker = {}
        self._valid = {}
        self._bounds = {}
        for name in self._names:
            self._marker[name] = self.DeclareDiscreteState(2)
            self._valid[name] = self.DeclareDiscreteState(1)
            self._bounds[name] = self.DeclareDiscreteState(EMPTY_BOUNDS)
            self.DeclareStateOutputPort(f"{name}_marker", self._marker[name])
            self.DeclareStateOutputPort(
                f"{name}_marker_valid", self._valid[name]
            )
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=offset, update=self._update
        )

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def colours(self) -> dict[str, MarkerColour]:
        return dict(self._colours)

    @property
    def max_motion_px(self) -> int | None:
        return self._max_motion_px

    def bounds_state_index(self, name: str) -> int:
        """The discrete state group of a marker's search bounds."""
        return self._bounds[name]

    def _windows(self, *, context, rgb) -> dict:
        """Each marker's search window of this frame (None: full frame)."""
        if self._max_motion_px is None:
            return {}
        image_size = (rgb.shape[1], rgb.shape[0])
        return {
            name: marker_search_window(
                bounds=context.get_discrete_state(bounds).get_value(),
                motion_px=self._max_motion_px,
                image_size=image_size,
                params=self._params,
            )
            for name, bounds in self._bounds.items()
        }

    def _update(self, context, discrete_state) -> EventStatus:
        rgb = image_rgb(port=self.get_input_port(), context=context)
        detections = (
            {}
            if rgb is None
            else detect_markers(
                rgb=rgb,
                colours=self._colours,
                params=self._params,
                rois=self._windows(context=context, rgb=rgb),
            )
        )
        for name in self._names:
            detection = detections.get(name)
            valid = detection is not None and detection.valid
            discrete_state.get_mutable_vector(self._valid[name]).SetAtIndex(
                0, 1.0 if valid else 0.0
            )
            bounds = discrete_state.get_mutable_vector(self._bounds[name])
            if valid:
                discrete_state.get_mutable_vector(
                    self._marker[name]
                ).SetFromVector(detection.centre)
                bounds.SetFromVector(np.asarray(detection.bounds, float))
            else:
                bounds.SetFromVector(EMPTY_BOUNDS)
        return EventStatus.Succeeded()
