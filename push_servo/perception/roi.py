"""Search windows: the detectors' work on a part of the image.

A window is ``(x0, y0, x1, y1)``, integers, the pixel columns x0..x1 - 1
and rows y0..y1 - 1 of the full image (half-open, as ``rgb[y0:y1,
x0:x1]``). The feature systems keep the bounds of their last valid
detection in their state and search the next frame in a window around
them (:func:`grow`); the detectors give the same result in the window as
on the full frame, or fall back to the full frame.

Why the result can be the same. The detectors' per-pixel steps (HSV
conversion, ``inRange``) give the same pixels in a window. Their
neighbourhood steps (a morphological closing or opening) differ only near
the window's edges: a chain of operations with kernel radii r_1..r_k makes
a pixel depend on the pixels within R = r_1 + ... + r_k of it, so the
window's mask equals the full frame's at every pixel at least R from an
edge of the window that lies inside the image (an edge on the image
border is the full frame's border too). A connected component whose
bounding box keeps ``R + 1`` from those edges (:func:`clear_of_edges`)
has all its pixels and all their neighbours in that exact zone: it is a
component of the full frame's mask, pixel for pixel. The later steps
(contours, hulls, colour profiles) are local to the object and read the
full image, in full-image coordinates, with the full image's border rules.
What a window cannot see is a blob of the same colour outside it; the
detectors' global choices ("the largest blob") are documented where they
are made.
"""

from __future__ import annotations

import cv2
import numpy as np

Window = tuple[int, int, int, int]

EMPTY_BOUNDS = np.zeros(4)
"""The state value of "no bounds" (a window with no pixels)."""

DEFAULT_MOTION_PX = 20
"""The feature systems' allowance (px) for an object's image motion
between two frames at 25 Hz. In the default parking episode the bounds
of a detection moved at most 2 px per frame for the box and 5 px for a
marker (the tools' 0.5 s segments are the fastest motions), and every
frame after the first was found in its window. A faster motion costs one
full-frame search, not a wrong result."""


def morphology_radius(*kernel_px: int) -> int:
    """R of a chain of morphological operations (erosions, dilations) with
    square kernels of these sizes, one per operation (an opening or a
    closing is two; kernels of size 1 or less are skipped): how far a
    pixel's result reaches."""
    return sum(k // 2 for k in kernel_px if k > 1)


def full_window(*, image_size: tuple[int, int]) -> Window:
    """The window of the whole image ``(width, height)``."""
    width, height = image_size
    return (0, 0, int(width), int(height))


def grow(
    *, bounds: np.ndarray, margin: int, image_size: tuple[int, int]
) -> Window | None:
    """The window of ``bounds`` (x0, y0, x1, y1) grown by ``margin`` px on
    each side and clipped to the image ``(width, height)``; None when the
    bounds are empty (x1 <= x0 or y1 <= y0) or not finite."""
    bounds = np.asarray(bounds, float)
    if not np.all(np.isfinite(bounds)):
        return None
    x0, y0, x1, y1 = bounds
    if x1 <= x0 or y1 <= y0:
        return None
    width, height = image_size
    window = (
        max(int(np.floor(x0)) - margin, 0),
        max(int(np.floor(y0)) - margin, 0),
        min(int(np.ceil(x1)) + margin, int(width)),
        min(int(np.ceil(y1)) + margin, int(height)),
    )
    if window[2] <= window[0] or window[3] <= window[1]:
        return None
    return window


def crop(*, image: np.ndarray, window: Window) -> np.ndarray:
    """The part of ``image`` in ``window`` (a view, no copy)."""
    x0, y0, x1, y1 = window
    return image[y0:y1, x0:x1]


def is_full(*, window: Window, image_size: tuple[int, int]) -> bool:
    return tuple(window) == full_window(image_size=image_size)


def clear_of_edges(
    *,
    boxes: np.ndarray,
    window: Window,
    image_size: tuple[int, int],
    band: int,
) -> bool:
    """Whether every box (N, 4) (x0, y0, x1, y1, window coordinates, half
    open) keeps ``band`` px from each edge of ``window`` that lies inside
    the image ``(width, height)``; edges on the image border do not
    count."""
    boxes = np.asarray(boxes).reshape(-1, 4)
    if len(boxes) == 0:
        return True
    wx0, wy0, wx1, wy1 = window
    width, height = image_size
    w, h = wx1 - wx0, wy1 - wy0
    left = band if wx0 > 0 else 0
    top = band if wy0 > 0 else 0
    right = w - (band if wx1 < width else 0)
    bottom = h - (band if wy1 < height else 0)
    return bool(
        np.all(boxes[:, 0] >= left)
        and np.all(boxes[:, 1] >= top)
        and np.all(boxes[:, 2] <= right)
        and np.all(boxes[:, 3] <= bottom)
    )


def contains(*, outer: Window, inner: Window) -> bool:
    """Whether window ``inner`` lies inside window ``outer``."""
    return (
        inner[0] >= outer[0]
        and inner[1] >= outer[1]
        and inner[2] <= outer[2]
        and inner[3] <= outer[3]
    )


def nonzero_window(*, mask: np.ndarray, pad: int) -> Window | None:
    """The bounding box of the nonzero pixels of a uint8 ``mask`` grown by
    ``pad`` and clipped to the mask (its coordinates); None if it is all
    zero.

    A chain of morphological operations of radius R (dilations treat the
    outside as 0, erosions as 255: OpenCV's defaults) gives the same
    result on this part as on the whole mask when ``pad`` >= 2 R, and
    zeros elsewhere: every result pixel within R of the part's inner
    edges is more than R from any nonzero input pixel, so it is 0 both
    ways, and every other one sees only pixels of the part.
    """
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0 or h == 0:
        return None
    height, width = mask.shape[:2]
    return (
        max(x - pad, 0),
        max(y - pad, 0),
        min(x + w + pad, width),
        min(y + h + pad, height),
    )


def shift(*, window: Window, by: tuple[int, int]) -> Window:
    """``window`` moved by ``by`` (dx, dy)."""
    dx, dy = by
    return (window[0] + dx, window[1] + dy, window[2] + dx, window[3] + dy)
