"""Small conversions between Drake images, numpy arrays and PNG files."""

from pathlib import Path

import cv2
import numpy as np
from pydrake.systems.sensors import ImageRgba8U


def as_rgb(image: np.ndarray) -> np.ndarray:
    """A contiguous (H, W, 3) uint8 RGB array of an RGB or RGBA array
    (``cv2.cvtColor`` drops alpha much faster than a strided copy)."""
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_RGBA2RGB)
    return np.ascontiguousarray(image[:, :, :3])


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
