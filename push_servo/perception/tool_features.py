"""``ToolFeatures``: the image of each tool's marker from a camera image.

The system wraps :func:`push_servo.perception.tool_detection.detect_markers`
(a plain function) in a ``LeafSystem`` that runs it once per camera frame,
like ``BoxFeatures`` (see :mod:`push_servo.perception.sampling`).
"""

from __future__ import annotations

from collections.abc import Sequence

from pydrake.common.value import Value
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from push_servo.perception.sampling import DEFAULT_PERIOD, image_rgb
from push_servo.perception.tool_detection import (
    DEFAULT_MARKER_COLOURS,
    MarkerColour,
    MarkerDetectionParams,
    detect_markers,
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
    """

    def __init__(
        self,
        *,
        names: Sequence[str] = DEFAULT_ARM_NAMES,
        colours: dict[str, MarkerColour] | None = None,
        period: float = DEFAULT_PERIOD,
        offset: float = 0.0,
        params: MarkerDetectionParams | None = None,
    ):
        super().__init__()
        colours = DEFAULT_MARKER_COLOURS if colours is None else colours
        missing = [name for name in names if name not in colours]
        if missing:
            raise ValueError(f"no marker colour for {missing}")
        self._names = tuple(names)
        self._colours = {name: colours[name] for name in self._names}
        self._params = MarkerDetectionParams() if params is None else params
        self.DeclareAbstractInputPort("image", Value(ImageRgba8U()))
        self._marker = {}
        self._valid = {}
        for name in self._names:
            self._marker[name] = self.DeclareDiscreteState(2)
            self._valid[name] = self.DeclareDiscreteState(1)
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

    def _update(self, context, discrete_state) -> EventStatus:
        rgb = image_rgb(port=self.get_input_port(), context=context)
        detections = (
            {}
            if rgb is None
            else detect_markers(
                rgb=rgb, colours=self._colours, params=self._params
            )
        )
        for name in self._names:
            detection = detections.get(name)
            valid = detection is not None and detection.valid
            discrete_state.get_mutable_vector(self._valid[name]).SetAtIndex(
                0, 1.0 if valid else 0.0
            )
            if valid:
                discrete_state.get_mutable_vector(
                    self._marker[name]
                ).SetFromVector(detection.centre)
        return EventStatus.Succeeded()
