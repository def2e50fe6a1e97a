"""The target: the box-top corners (and fiducials) detected in the image
of the box at its goal, as the controller is given them."""

import dataclasses as dc

import numpy as np
from pydrake.systems.sensors import ImageRgba8U

from push_servo.config_io import ConfigError
from push_servo.perception.box_detection import (
    BoxDetectionParams,
    detect_box_top,
)
from push_servo.perception.fiducials import detect_fiducials
from push_servo.scene.box_model import patch_square_in_face


class TargetNotFound(ConfigError):
    """The target image does not show the box top (an impossible goal)."""


def box_detection_params(*, box_size) -> BoxDetectionParams:
    """Detector parameters for a box of the given nominal top-face size
    (where its corner patch is)."""
    return dc.replace(
        BoxDetectionParams(),
        patch_square_in_face=patch_square_in_face(size=box_size),
    )


def target_corners(
    *, target_image: ImageRgba8U, box_size=(0.40, 0.30)
) -> np.ndarray:
    """The ordered box-top corners in the target image."""
    rgb = np.asarray(target_image.data)[:, :, :3]
    detection = detect_box_top(
        rgb=rgb, params=box_detection_params(box_size=box_size)
    )
    if not detection.valid:
        raise TargetNotFound(
            "the goal pose does not put the box top in view of the left "
            f"camera ({detection.reason})"
        )
    return detection.corners


@dc.dataclass
class TargetFeatures:
    """The target as the controller is given it: the box-top corners (4, 2)
    of the left image of the box at its goal, in the object-fixed order,
    and the fiducials (4, 2) seen in that image (None without fiducials)."""

    corners: np.ndarray
    fiducials: np.ndarray | None = None


def target_from_image(
    *, target_image: ImageRgba8U, box_size=(0.40, 0.30)
) -> TargetFeatures:
    """The target detected in the target image (raises TargetNotFound)."""
    return TargetFeatures(
        corners=target_corners(target_image=target_image, box_size=box_size),
        fiducials=detect_fiducials(rgb=np.asarray(target_image.data)[:, :, :3]),
    )
