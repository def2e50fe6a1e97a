"""Detection of the tools' coloured marker spheres in a colour image.

Each pushing tool carries a saturated marker sphere on its shaft (left arm
green ``0 0.8 0``, right arm blue ``0 0.25 1``; ``models/tools``).
:func:`detect_markers` returns, per named colour, the sub-pixel image of
the sphere's centre. It uses the image only (no camera model).

Method
------
1. **Colour segmentation** in HSV: a hue band per marker with a saturation
   floor and a low value floor (the sphere's shading darkens its rim, but
   leaves its hue), a small opening, the largest connected component.
2. **A first circle**: ``cv2.minEnclosingCircle`` of the component's outer
   contour. The image of a sphere is a disc (exactly an ellipse, longer
   away from the principal point by 1 / cos of the off-axis angle, whose
   centre is within 0.1 px of the image of the sphere centre for a 2.5 cm
   sphere at 1-2 m). The rod that holds the marker hides a wedge of it
   from above, the box top may cut its bottom (a tool touching the box's
   far side); the enclosing circle is still the disc as long as the
   visible outline spans more than a half circle. The blob's centroid
   (image moments) would be pulled away from the hidden parts, so it is
   not used.
3. **Sub-pixel outline** (:func:`outline_points`): rays across the first
   circle, sampled bilinearly; on each ray the transition from marker to
   non-marker colour is located by the coverage integral between the
   local rim colour and the local outside colour. A ray counts only if it
   starts inside the marker and leaves it, with enough contrast.
4. **Robust circle fit**: algebraic (Kasa) least-squares circles through
   the outline points within shrinking gates around the previous circle
   (seeded with the enclosing circle, so points on an occluder's edge,
   well inside the circle, never enter). Two rounds, the second with rays
   from the refined circle. Fitting the visible outline, not the area,
   keeps the centre unbiased by what is hidden.

``valid`` is False (centre NaN, ``reason`` says why) when no blob of the
colour is large enough, the blob touches the image border, the outline has
too few points or spans too small an angle, the fitted circle does not
match the blob, or the blob fills too little of the circle (mostly hidden).

Search windows (``rois``): steps 1 and 2 can run on a window around a
marker's last detection (:func:`marker_search_window`); the rays read the
full image. A window's result is taken only when it is valid and every
blob of the colour keeps clear of the window's inner edges; it then
equals the full frame's, unless a larger blob of the colour lies outside
the window.

Accuracy (``tests/perception``, 640 x 480, two camera poses, tools posed in
view, including touching the box): centre error 0.15 px median, 0.68 px
in the worst case (a tool touching the box's far side, its marker cut by
the rod above and the box top below).
"""

from __future__ import annotations

import dataclasses as dc

import cv2
import numpy as np

from push_servo.images import as_rgb
from push_servo.perception import roi


@dc.dataclass(frozen=True)
class MarkerColour:
    """The HSV band of one marker colour (OpenCV hue, 0..180)."""

    hue: tuple[int, int]
    min_saturation: int = 100
    # Low: the sphere's shading darkens its rim, whose hue stays.
    min_value: int = 15

    @staticmethod
    def from_rgb(*, rgb: tuple[float, float, float], hue_tol: int = 10):
        """The band around the hue of an RGB colour (components in [0, 1])."""
        pixel = np.uint8(np.round(np.asarray(rgb) * 255)).reshape(1, 1, 3)
        hue = int(cv2.cvtColor(pixel, cv2.COLOR_RGB2HSV)[0, 0, 0])
        return MarkerColour(
            hue=(max(hue - hue_tol, 0), min(hue + hue_tol, 180))
        )


# The tools' marker colours (models/tools/pusher_tool_{left,right}.sdf).
LEFT_MARKER_RGB = (0.0, 0.8, 0.0)
RIGHT_MARKER_RGB = (0.0, 0.25, 1.0)
DEFAULT_MARKER_COLOURS = {
    "iiwa_left": MarkerColour.from_rgb(rgb=LEFT_MARKER_RGB),
    "iiwa_right": MarkerColour.from_rgb(rgb=RIGHT_MARKER_RGB),
}


@dc.dataclass(frozen=True)
class MarkerDetectionParams:
    """The tunables of :func:`detect_markers`."""

    open_px: int = 3
    min_area_px: float = 12.0
    # Rays across the outline: number, half length and sample step (px),
    # and where the local inner and outer colours are taken (px from the
    # transition), with their smallest contrast (RGB distance).
    num_rays: int = 90
    profile_half_px: float = 3.0
    profile_step_px: float = 0.25
    inner_px: float = 0.75
    outer_px: float = 1.25
    min_contrast: float = 30.0
    # Robust circle: residual gates (px) of the successive refits.
    residual_gates_px: tuple[float, ...] = (1.5, 0.8, 0.6)
    refine_iterations: int = 2
    # Validity: outline points, their angular span, fitted radius over the
    # first (enclosing) radius, blob area over the fitted disc area.
    min_edge_points: int = 12
    min_coverage_deg: float = 150.0
    radius_ratio: tuple[float, float] = (0.7, 1.3)
    min_fill: float = 0.35
    border_margin_px: int = 1


@dc.dataclass
class MarkerDetection:
    """One marker: ``centre`` (2,) pixels (integer values are pixel
    centres), ``radius`` px, ``valid``; diagnostics: ``area_px`` of the
    blob, ``num_edge_points`` used by the circle fit, ``rms_px`` its RMS
    residual, ``reason`` ("" when valid), ``bounds`` (x0, y0, x1, y1; half
    open, full image) the blob's pixel box when valid (what
    :func:`marker_search_window` grows into the next frame's search
    window) and ``searched`` ("window" or "full", see
    :func:`detect_markers`)."""

    centre: np.ndarray
    radius: float
    valid: bool
    area_px: float = 0.0
    num_edge_points: int = 0
    rms_px: float = np.nan
    reason: str = ""
    bounds: roi.Window | None = None
    searched: str = "full"

    @staticmethod
    def invalid(reason: str, area_px: float = 0.0) -> MarkerDetection:
        return MarkerDetection(
            centre=np.full(2, np.nan),
            radius=np.nan,
            valid=False,
            area_px=area_px,
            reason=reason,
        )


def fit_circle(*, points: np.ndarray) -> tuple[np.ndarray, float]:
    """The algebraic (Kasa) least-squares circle through points (N, 2):
    x^2 + y^2 + D x + E y + F = 0. Returns (centre, radius)."""
    x, y = points[:, 0], points[:, 1]
    A = np.column_stack([x, y, np.ones_like(x)])
    b = -(x**2 + y**2)
    (D, E, F), *_ = np.linalg.lstsq(A, b, rcond=None)
    centre = np.array([-D / 2, -E / 2])
    radius = float(np.sqrt(max(centre @ centre - F, 0.0)))
    return centre, radius


def _robust_circle(
    points: np.ndarray,
    centre: np.ndarray,
    radius: float,
    *,
    gates: tuple[float, ...],
):
    """Circle through the points near a first circle: the points within
    each gate (px, from the circle of the previous round) are refitted."""
    used = points
    for gate in gates:
        residual = np.linalg.norm(points - centre, axis=1) - radius
        keep = np.abs(residual) <= gate
        if keep.sum() < 3:
            break
        used = points[keep]
        centre, radius = fit_circle(points=used)
    residual = np.linalg.norm(used - centre, axis=1) - radius
    rms = float(np.sqrt(np.mean(residual**2))) if len(used) else np.nan
    return centre, radius, used, rms


def _is_marker(*, colours: np.ndarray, colour: MarkerColour) -> np.ndarray:
    """The mask test of :func:`detect_marker` on RGB colours (N, 3)."""
    rgb = np.clip(colours, 0, 255).astype(np.uint8).reshape(-1, 1, 3)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).reshape(-1, 3)
    return (
        (hsv[:, 0] >= colour.hue[0])
        & (hsv[:, 0] <= colour.hue[1])
        & (hsv[:, 1] >= colour.min_saturation)
        & (hsv[:, 2] >= colour.min_value)
    )


def outline_points(
    *,
    rgbf: np.ndarray,
    centre: np.ndarray,
    radius: float,
    colour: MarkerColour,
    params: MarkerDetectionParams,
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel outline points of a marker along rays from a first circle.

    Each ray is sampled (bilinear, ``profile_step_px``) from
    ``radius - profile_half_px`` to ``radius + profile_half_px``. It must
    start inside the marker (hue test); the transition is the last marker
    sample before the first non-marker one. The edge is located by the
    coverage integral between two local colours: c_in ``inner_px`` inside
    the transition and c_out ``outer_px`` past it. Taking c_in at the rim,
    not deeper inside, matters: the sphere's shading darkens its rim, and
    a c_in taken 3 px inside moved the edge inward where the rim is
    darkest (on the test renders the centre error went from 0.12 to 0.31 px
    median, and past 1 px at worst, with the bias toward the lit side;
    the hue test at the transition is shading-invariant). Returns (points
    (K, 2), their ray angles (K,)).
    """
    p = params
    angles = np.linspace(0, 2 * np.pi, p.num_rays, endpoint=False)
    normals = np.column_stack([np.cos(angles), np.sin(angles)])
    half = min(p.profile_half_px, 0.8 * radius)
    s = np.arange(-half, half + 1e-9, p.profile_step_px)
    xy = (centre + radius * normals)[:, None, :] + (
        s[None, :, None] * normals[:, None, :]
    )
    xy = xy.astype(np.float32)
    prof = cv2.remap(
        rgbf,
        np.ascontiguousarray(xy[..., 0]),
        np.ascontiguousarray(xy[..., 1]),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=(0, 0, 0),
    )
    n_rays, n_samples = prof.shape[:2]
    inside = _is_marker(colours=prof.reshape(-1, 3), colour=colour).reshape(
        n_rays, n_samples
    )
    k_in = max(1, int(round(p.inner_px / p.profile_step_px)))
    k_out = max(1, int(round(p.outer_px / p.profile_step_px)))
    # Index of the first non-marker sample on each ray.
    first_out = np.argmax(~inside, axis=1)
    last_in = first_out - 1
    lo = last_in - k_in
    hi = last_in + k_out
    ok = inside[:, 0] & (~inside).any(axis=1) & (lo >= 0) & (hi < n_samples)
    rows = np.flatnonzero(ok)
    lo, hi = lo[rows], hi[rows]
    ok_rows = ~inside[rows, hi]
    rows, lo, hi = rows[ok_rows], lo[ok_rows], hi[ok_rows]
    c_in = prof[rows, lo]
    c_out = prof[rows, hi]
    d = c_in - c_out
    d2 = np.einsum("ij,ij->i", d, d)
    good = d2 >= p.min_contrast**2
    rows, lo, c_out = rows[good], lo[good], c_out[good]
    d, d2 = d[good], d2[good]
    width = k_in + k_out + 1
    idx = lo[:, None] + np.arange(width)[None, :]
    window = prof[rows[:, None], idx]  # (K, width, 3)
    a = np.einsum("kwc,kc->kw", window - c_out[:, None, :], d) / d2[:, None]
    a = np.clip(a, 0.0, 1.0)
    integral = p.profile_step_px * (a.sum(axis=1) - 0.5 * (a[:, 0] + a[:, -1]))
    offset = s[lo] + integral
    points = centre + (radius + offset)[:, None] * normals[rows]
    return points, angles[rows]


def angular_coverage_deg(angles: np.ndarray) -> float:
    """The total angle covered by rays (largest gap removed)."""
    if len(angles) < 2:
        return 0.0
    a = np.sort(np.mod(angles, 2 * np.pi))
    gaps = np.diff(np.r_[a, a[0] + 2 * np.pi])
    return float(np.rad2deg(2 * np.pi - gaps.max()))


class OutsideWindow(Exception):
    """The search window may have cut the blob: search the full frame."""


def morphology_radius(*, params: MarkerDetectionParams) -> int:
    """How far (px) the opening of the mask reaches."""
    return roi.morphology_radius(params.open_px, params.open_px)


def marker_search_window(
    *,
    bounds: np.ndarray,
    motion_px: int,
    image_size: tuple[int, int],
    params: MarkerDetectionParams | None = None,
) -> roi.Window | None:
    """The window in which to search the next frame for a marker found in
    ``bounds`` (``MarkerDetection.bounds``): grown by the largest image
    motion between frames, ``motion_px``, and by the opening's reach
    plus one pixel (the band :func:`detect_marker` needs clear inside the
    window's edges), clipped to the image ``(width, height)``. The rays
    and the border rule read the full image and need no margin. None for
    empty bounds."""
    p = MarkerDetectionParams() if params is None else params
    margin = int(motion_px) + morphology_radius(params=p) + 1
    return roi.grow(bounds=bounds, margin=margin, image_size=image_size)


def detect_marker(
    *,
    rgb: np.ndarray,
    hsv: np.ndarray,
    colour: MarkerColour,
    params: MarkerDetectionParams,
    window: roi.Window | None = None,
) -> MarkerDetection:
    """Detects one marker (see the module docstring) in the full image
    ``rgb``; ``hsv`` is the HSV image of ``window`` (of the full image
    when None).

    Raises:
        OutsideWindow: (in a window) a blob of the colour comes within the
            opening's reach of an inner edge of the window.
    """
    p = params
    height, width = rgb.shape[:2]
    image_size = (width, height)
    if window is None:
        window = roi.full_window(image_size=image_size)
    lo = np.array([colour.hue[0], colour.min_saturation, colour.min_value])
    hi = np.array([colour.hue[1], 255, 255])
    mask = cv2.inRange(hsv, lo.astype(np.uint8), hi.astype(np.uint8))
    # The opening and the contours on the part around the marker-coloured
    # pixels (the same result, see roi.nonzero_window), in window pixels.
    radius = morphology_radius(params=p)
    part = roi.nonzero_window(mask=mask, pad=2 * radius)
    if part is None:
        return MarkerDetection.invalid("no blob of the marker colour")
    mask = roi.crop(image=mask, window=part)
    if p.open_px > 1:
        mask = cv2.morphologyEx(
            mask, cv2.MORPH_OPEN, np.ones((p.open_px, p.open_px), np.uint8)
        )
    contours, _ = cv2.findContours(
        mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE, offset=part[:2]
    )
    if not contours:
        return MarkerDetection.invalid("no blob of the marker colour")
    if not roi.is_full(window=window, image_size=image_size):
        rects = np.array([cv2.boundingRect(c) for c in contours])
        rects[:, 2:] += rects[:, :2]
        if not roi.clear_of_edges(
            boxes=rects, window=window, image_size=image_size, band=radius + 1
        ):
            raise OutsideWindow
    # The largest blob (by the area its outer contour encloses). A bigger
    # blob of the colour outside a search window would be chosen on the
    # full frame (the scene has none).
    contour = max(contours, key=cv2.contourArea)
    x, y, w, h = cv2.boundingRect(contour)
    bx, by = x - part[0], y - part[1]
    area = float(np.count_nonzero(mask[by : by + h, bx : bx + w]))
    # From here on: full-image pixels.
    x, y = x + window[0], y + window[1]
    contour = contour + np.array(window[:2], contour.dtype)
    if area < p.min_area_px:
        return MarkerDetection.invalid("marker blob too small", area)
    m = p.border_margin_px
    if x < m or y < m or x + w > width - m or y + h > height - m:
        return MarkerDetection.invalid("marker touches the image border", area)
    contour = contour.reshape(-1, 2)
    (cx, cy), r0 = cv2.minEnclosingCircle(contour.astype(np.float32))
    # The enclosing circle passes through the outer pixel centres; the
    # outline is half a pixel further out.
    centre, radius = np.array([cx, cy], float), float(r0) + 0.5
    r_first = radius

    # Rays are read from a float copy of the part of the image around the
    # blob (outside it: black, never marker-coloured).
    margin = int(np.ceil(p.profile_half_px + radius)) + 2
    rx0, ry0 = max(x - margin, 0), max(y - margin, 0)
    rx1, ry1 = min(x + w + margin, width), min(y + h + margin, height)
    origin = np.array([rx0, ry0], float)
    rgbf = rgb[ry0:ry1, rx0:rx1, :3].astype(np.float32)
    used, rms, coverage = np.zeros((0, 2)), np.nan, 0.0
    for _ in range(p.refine_iterations):
        points, angles = outline_points(
            rgbf=rgbf,
            centre=centre - origin,
            radius=radius,
            colour=colour,
            params=p,
        )
        points = points + origin
        if len(points) < p.min_edge_points:
            break
        new_centre, new_radius, used, rms = _robust_circle(
            points, centre, radius, gates=p.residual_gates_px
        )
        keep = (
            np.abs(np.linalg.norm(points - new_centre, axis=1) - new_radius)
            <= p.residual_gates_px[-1]
        )
        coverage = angular_coverage_deg(angles[keep])
        centre, radius = new_centre, new_radius

    def invalid(reason):
        return MarkerDetection(
            centre=np.full(2, np.nan),
            radius=np.nan,
            valid=False,
            area_px=area,
            num_edge_points=len(used),
            rms_px=rms,
            reason=reason,
        )

    if len(used) < p.min_edge_points:
        return invalid("too few outline points")
    if coverage < p.min_coverage_deg:
        return invalid("too little of the outline is seen")
    if not (p.radius_ratio[0] <= radius / r_first <= p.radius_ratio[1]):
        return invalid("outline circle does not match the blob")
    if area < p.min_fill * np.pi * radius**2:
        return invalid("too little of the marker is seen")
    return MarkerDetection(
        centre=centre,
        radius=radius,
        valid=True,
        area_px=area,
        num_edge_points=len(used),
        rms_px=rms,
        bounds=(int(x), int(y), int(x + w), int(y + h)),
        searched="full"
        if roi.is_full(window=window, image_size=image_size)
        else "window",
    )


def detect_markers(
    *,
    rgb: np.ndarray,
    colours: dict[str, MarkerColour] | None = None,
    params: MarkerDetectionParams | None = None,
    rois: dict[str, roi.Window | None] | None = None,
) -> dict[str, MarkerDetection]:
    """Detects each named marker colour in an RGB image (H, W, 3) uint8.

    ``colours`` maps a name (e.g. the arm's name) to its
    :class:`MarkerColour` (``DEFAULT_MARKER_COLOURS`` if None). Returns a
    :class:`MarkerDetection` per name; see the module docstring.

    ``rois`` maps a name to a search window (x0, y0, x1, y1) of the full
    image (see :func:`marker_search_window`) or None. A marker with a
    window is segmented in it alone; that result is taken when it is
    valid and no blob of the colour comes near the window's inner edges,
    and it is then the full frame's result (unless a larger blob of the
    colour lies outside the window). Otherwise the full frame is
    searched. Pixel coordinates are always the full image's.
    """
    colours = DEFAULT_MARKER_COLOURS if colours is None else colours
    p = MarkerDetectionParams() if params is None else params
    rois = {} if rois is None else rois
    rgb = as_rgb(rgb)
    full_hsv = None
    detections = {}
    for name, colour in colours.items():
        window = rois.get(name)
        if window is not None:
            window = tuple(int(v) for v in window)
            hsv = cv2.cvtColor(
                roi.crop(image=rgb, window=window), cv2.COLOR_RGB2HSV
            )
            try:
                detection = detect_marker(
                    rgb=rgb, hsv=hsv, colour=colour, params=p, window=window
                )
            except OutsideWindow:
                detection = None
            if detection is not None and detection.valid:
                detections[name] = detection
                continue
        if full_hsv is None:
            full_hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        detections[name] = detect_marker(
            rgb=rgb, hsv=full_hsv, colour=colour, params=p
        )
    return detections
