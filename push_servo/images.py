"""Small conversions between Drake images, numpy arrays and PNG files."""

from pathlib import Path

import cv2
import numpy as np
from pydrake.systems.sensors import ImageRgba8U


def rgb_array(image: ImageRgba8U) -> np.ndarray:
    """The (height, width, 3) uint8 RGB array of a Drake colour image."""
    return np.asarray(image.data)[:, :, :3].copy()


def write_png(*, rgb: np.ndarray, path: str | Path) -> Path:
    """Writes an RGB array as PNG and returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path
