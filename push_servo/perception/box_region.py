"""The box top's region in the image: steps 1-3 of ``box_detection``.

:func:`top_region` segments the top (HSV masks, a closing and an opening),
keeps the largest connected component with those near its size, and
returns the region's area, bounding box, outer contour and convex hull in
full-image pixels, on the full frame or in a search window (see
:mod:`push_servo.perception.roi`). ``params`` is a ``BoxDetectionParams``.

On the full frame the morphology and the components run on the part of
the mask around its nonzero pixels (:func:`roi.nonzero_window`), which
gives the same result at a fraction of the cost. In a window the result
is the full frame's when every top-coloured component of the window keeps
clear of the window's inner edges (``roi.clear_of_edges``); otherwise
:class:`OutsideWindow` is raised and the caller searches the full frame.
One global step can still differ: the largest component, and those of at
least ``min_component_fraction`` of its size, are chosen among the
components the window sees; a top-coloured blob wholly outside the
window, of that size, would join (or replace) the region on the full
frame. The scene has no other top-coloured object.
"""

from __future__ import annotations

import dataclasses as dc
from typing import TYPE_CHECKING

import cv2
import numpy as np

from push_servo.perception import roi
from push_servo.perception.box_outline import Rejected

if TYPE_CHECKING:
    from push_servo.perception.box_detection import BoxDetectionParams


class OutsideWindow(Exception):
    """The search window may have cut the top: search the full frame."""


def colour_mask(*, hsv: np.ndarray, hue: tuple[int, int], params) -> np.ndarray:
    """The uint8 mask (0/255) of the pixels of ``hsv`` in a hue band with
    at least ``params.min_saturation`` and ``params.min_value``."""
    lo = np.array([hue[0], params.min_saturation, params.min_value], np.uint8)
    hi = np.array([hue[1], 255, 255], np.uint8)
    return cv2.inRange(hsv, lo, hi)


def morphology_radius(*, params: BoxDetectionParams) -> int:
    """How far (px) the clean-up (the closing, then the opening) reaches."""
    p = params
    return roi.morphology_radius(p.close_px, p.close_px, p.open_px, p.open_px)


def box_search_window(
    *,
    bounds: np.ndarray,
    motion_px: int,
    image_size: tuple[int, int],
    params: BoxDetectionParams,
) -> roi.Window | None:
    """The window in which to search the next frame for a top found in
    ``bounds`` (``BoxDetection.bounds``): the bounds grown by the largest
    image motion between frames, ``motion_px``, and by the clean-up's
    reach plus one pixel (the band ``detect_box_top`` needs clear
    inside the window's edges), clipped to the image ``(width,
    height)``. None for empty bounds.

    The sub-pixel edges read colour profiles up to ``profile_half_px``
    outside the quadrilateral, and the border rules refer to the image's
    border; both read the full image, so they need no margin here.
    """
    margin = int(motion_px) + morphology_radius(params=params) + 1
    return roi.grow(bounds=bounds, margin=margin, image_size=image_size)


@dc.dataclass
class TopRegion:
    """The top region (steps 1-3), in full-image pixels: its area,
    bounding box (x0, y0, x1, y1), outer contour and convex hull, and the
    patch's magenta mask of the searched ``window`` (its pixel (0, 0) is
    the window's corner)."""

    area: float
    box: tuple[int, int, int, int]
    contour: np.ndarray
    hull: np.ndarray
    magenta: np.ndarray
    window: roi.Window


def _clean(*, top: np.ndarray, params: BoxDetectionParams) -> np.ndarray:
    """Step 2: a closing fills the patch's seam, an opening removes
    specks."""
    p = params
    top = cv2.morphologyEx(
        top, cv2.MORPH_CLOSE, np.ones((p.close_px, p.close_px), np.uint8)
    )
    return cv2.morphologyEx(
        top, cv2.MORPH_OPEN, np.ones((p.open_px, p.open_px), np.uint8)
    )


def top_region(
    *,
    rgb: np.ndarray,
    window: roi.Window | None,
    params: BoxDetectionParams,
) -> TopRegion:
    """Steps 1-3 on the full ``rgb`` image (H, W, 3) or in ``window``.

    Raises:
        Rejected: no top region, too small, or touching the image border.
        OutsideWindow: (in a window) a top-coloured component comes within
            the morphology's reach of an inner edge of the window.
    """
    p = params
    height, width = rgb.shape[:2]
    image_size = (width, height)
    if window is None:
        window = roi.full_window(image_size=image_size)
    ox, oy = window[0], window[1]
    # Step 1, per pixel.
    hsv = cv2.cvtColor(roi.crop(image=rgb, window=window), cv2.COLOR_RGB2HSV)
    yellow = colour_mask(hsv=hsv, hue=p.top_hue, params=p)
    magenta = colour_mask(hsv=hsv, hue=p.patch_hue, params=p)
    top = cv2.bitwise_or(yellow, magenta)
    # Steps 2 and 3 on the part around the top-coloured pixels.
    radius = morphology_radius(params=p)
    part = roi.nonzero_window(mask=top, pad=2 * radius)
    if part is None:
        raise Rejected("no top-coloured region")
    px, py = part[0], part[1]
    top = _clean(top=roi.crop(image=top, window=part), params=p)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(top, connectivity=8)
    if n <= 1:
        raise Rejected("no top-coloured region")
    stats = stats[1:]
    x0s = stats[:, cv2.CC_STAT_LEFT] + px
    y0s = stats[:, cv2.CC_STAT_TOP] + py
    x1s = x0s + stats[:, cv2.CC_STAT_WIDTH]
    y1s = y0s + stats[:, cv2.CC_STAT_HEIGHT]
    if not roi.is_full(window=window, image_size=image_size):
        if not roi.clear_of_edges(
            boxes=np.column_stack([x0s, y0s, x1s, y1s]),
            window=window,
            image_size=image_size,
            band=radius + 1,
        ):
            raise OutsideWindow
    areas = stats[:, cv2.CC_STAT_AREA]
    largest = float(areas.max())
    if largest < p.min_top_area_px:
        raise Rejected("top region too small", top_area_px=largest)
    keep = np.flatnonzero(areas >= p.min_component_fraction * largest)
    top_area = float(areas[keep].sum())
    # The region's bounding box in the part, then in the full image.
    bx0, by0 = x0s[keep].min(), y0s[keep].min()
    bx1, by1 = x1s[keep].max(), y1s[keep].max()
    x0, y0, x1, y1 = bx0 + ox, by0 + oy, bx1 + ox, by1 + oy
    m = p.border_margin_px
    if x0 < m or y0 < m or x1 > width - m or y1 > height - m:
        raise Rejected(
            "top region touches the image border", top_area_px=top_area
        )
    # The work from here on is on the region's bounding box.
    labels = labels[by0 - py : by1 - py, bx0 - px : bx1 - px]
    region = np.isin(labels, keep + 1).astype(np.uint8) * 255
    contours, _ = cv2.findContours(
        region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE, offset=(x0, y0)
    )
    contour = np.concatenate(contours).reshape(-1, 2)
    hull = cv2.convexHull(contour).reshape(-1, 2)
    return TopRegion(
        area=top_area,
        box=(int(x0), int(y0), int(x1), int(y1)),
        contour=contour,
        hull=hull,
        magenta=magenta,
        window=window,
    )
