"""Detection of the box's top face in a colour image: four ordered corners.

The box top carries a saturated yellow slab with a magenta square patch in
its (+x, +y) corner (``models/box/box.sdf``). :func:`detect_box_top` finds
the slab's visible top face and returns its four corners in the
object-fixed order of the SDF (corner 0 at the patch, then counter-clockwise
seen from above) and the image of the face centre. It uses the image only:
no camera model, no pose (the controller is uncalibrated).

Method
------
1. **Colour segmentation** in HSV (hue is unchanged by the diffuse shading
   of the renderer, so one hue band holds the whole top): a yellow mask for
   the slab and a magenta mask for the patch; their union is the top.
2. **Morphological clean-up**: a closing fills the anti-aliased seam around
   the patch, an opening removes specks.
3. **The top region**: the largest connected component, together with every
   component at least ``min_component_fraction`` of its size (an arm or a
   tool rod that crosses the top in the image cuts it in pieces; they are
   all the top).
4. **A first quadrilateral from the convex hull**
   (:func:`box_outline.initial_quad`): ``cv2.approxPolyDP`` on the hull of
   the region. The hull bridges
   notches cut by occluders in an edge. When an occluder hides a corner the
   polygon has more than four sides; four of them are the (partly visible)
   box edges, chosen as the convex quad that contains the hull, has nearly
   parallel opposite sides and needs the least hidden area; intersecting
   their lines recovers the hidden corner.
5. **Sub-pixel edges** (:func:`box_outline.edge_offsets`): along each
   side, short colour profiles across the edge (one per pixel, the side's
   ends trimmed) are read with bilinear interpolation. Each profile is
   turned into a coverage fraction a(s) by projecting its colours onto the
   segment between its own inner (top) and outer (background) colour, so
   the edge is found against any background (table, the box's dark side,
   an arm).
   The edge is where the integral of a(s) puts it (the area, or first-
   moment, edge estimator), unbiased for any symmetric blur such as the
   renderer's anti-aliasing. A profile counts only if its inner end is
   top-coloured and its outer end is not, so the parts of an edge hidden by
   an occluder give no points; profiles next to a hidden part are dropped
   too (they mix three colours).
6. **Robust lines**: ``cv2.fitLine`` (Huber) on each side's edge points,
   residual outliers dropped, a least-squares refit; the corners are the
   intersections of consecutive lines. Steps 5 and 6 run twice, the second
   time along the refined sides. Lines fitted to a whole edge are
   sub-pixel by nature and need no visible corner; ``cv2.cornerSubPix`` on
   the grey image, tried on the same renders, was four times less accurate
   (median 0.43 px against 0.10 px) and needs the corner in view.
7. **Order**: the corners are arranged so that they run counter-clockwise
   *on the screen* (the image as displayed, v pointing down), which makes
   their shoelace sum in (u, v) pixel coordinates negative. A camera above
   the table looking down sees the top face from above, so the object's
   counter-clockwise order seen from above is counter-clockwise on the
   screen (the y-down image convention does not mirror it: the image is
   what a viewer above sees). Corner 0 is the one nearest the patch
   centroid. A check in face coordinates follows: the homography of the
   four ordered corners to the unit square must put the patch pixels on
   the patch's square of ``box.sdf`` (object knowledge, not calibration);
   a wrong corner, an occluder's edge taken for a box edge on the patch's
   side, or a mirror image fail it.
8. **Centroid**: the intersection of the diagonals. Under perspective the
   image of the face centre is the intersection of the images of the
   diagonals (lines map to lines, incidence is kept), whereas the pixel
   mean of the region is pulled towards the nearer, larger-looking half.

The detection is invalid (``valid`` False, corners and centroid NaN,
``reason`` says why) when no top is seen, the region touches the image
border, an edge has too little support, the quadrilateral is implausible
(not convex, angles out of bounds, region area not matching the quad
area, a corner outside the image), or the patch is not seen, not clearly
at one corner or not where it belongs on the face.

Search window (``roi``): steps 1-3 can run on a window of the image
around the last detection (:func:`box_search_window`,
:mod:`push_servo.perception.roi`); the later steps read the full image in
full-image coordinates. The window's result is taken only when it is
valid and the components and the quadrilateral keep clear of the
window's inner edges; it then equals the full frame's (tested in
``tests/perception/test_perception_roi.py``), unless another
top-coloured blob lies outside the window (:mod:`box_region`).

Accuracy, measured in ``tests/perception`` on 640 x 480 renders of the
scene (box poses across the work area, yaws all round, two head poses,
both cameras): median corner error 0.07-0.11 px, worst 0.63 px;
centroid median 0.05-0.07 px, worst 0.33 px.

Occlusion, measured by painting grey occluders over renders (hidden
fraction = hidden top pixels / top pixels; median corner error < 1 px):
a disc over any one corner but the patch corner hides 28-50 % before the
detection turns invalid (25 % asserted); a straight cut across a corner,
12-30 % (10 % asserted); a notch from the middle of an edge, 60 % of its
width, through the whole top (55-60 %, 50 % asserted); random tool-like
bars 8-40 px wide, always up to 10 %, 90 % of the cases up to 30 %. The
patch must stay in view. Limitation: an occluder whose edge is straight
and nearly parallel to a box edge, hiding that whole edge, can be taken
for the edge (the box then looks smaller); on the patch's two edges the
face-coordinate check catches it, on the other two it may not.
"""

from __future__ import annotations

import dataclasses as dc

import cv2
import numpy as np

from push_servo.images import as_rgb
from push_servo.perception import roi
from push_servo.perception.box_outline import (
    NUM_CORNERS,
    Rejected,
    corner_angles_deg,
    initial_quad,
    intersect_lines,
    is_convex,
    refined_corners,
    signed_area,
)
from push_servo.perception.box_region import (
    OutsideWindow,
    TopRegion,
    box_search_window,
    colour_mask,
    top_region,
)

__all__ = [
    "NUM_CORNERS",
    "BoxDetection",
    "BoxDetectionParams",
    "box_search_window",
    "colour_mask",
    "detect_box_top",
    "patch_face_coordinates",
    "quad_centroid",
    "signed_area",
]


@dc.dataclass(frozen=True)
class BoxDetectionParams:
    """The tunables of :func:`detect_box_top`.

    Hues are OpenCV's (0..180, i.e. degrees / 2). The top slab's yellow
    (1, 0.85, 0) has hue 25.5, the patch's magenta (1, 0, 1) has hue 150;
    the iiwa's orange (1, 0.42, 0.04) has hue 12, outside the yellow band.
    """

    top_hue: tuple[int, int] = (18, 34)
    patch_hue: tuple[int, int] = (138, 162)
    min_saturation: int = 120
    min_value: int = 50
    # Morphology kernel sizes (px).
    close_px: int = 5
    open_px: int = 3
    # Components at least this fraction of the largest join the top region.
    min_component_fraction: float = 0.05
    # Smallest accepted top region and patch, in pixels.
    min_top_area_px: float = 300.0
    min_patch_area_px: float = 8.0
    # approxPolyDP tolerances (fractions of the hull perimeter), in turn.
    approx_epsilons: tuple[float, ...] = (0.004, 0.008, 0.015)
    # Choosing the box edges among the hull's sides (see initial_quad):
    # contour-to-side tolerance (px), most sides tried, and the largest
    # angle between opposite sides of a plausible quad.
    side_tol_px: float = 1.5
    max_candidate_sides: int = 8
    max_opposite_angle_deg: float = 15.0
    # Sub-pixel edges: fraction of each side trimmed at both ends, half
    # length of a profile (px), sample step along a profile (px).
    edge_trim: float = 0.06
    profile_half_px: float = 3.5
    profile_step_px: float = 0.5
    # Smallest colour contrast (RGB distance) between a profile's ends.
    min_contrast: float = 40.0
    # Line fit: residual above which an edge point is dropped (px).
    max_residual_px: float = 0.8
    # Accepted profiles this close (samples, ~px) to a rejected one are
    # dropped too.
    edge_erode_samples: int = 3
    # A side needs edge points over at least this fraction of its length.
    min_edge_support: float = 0.12
    refine_iterations: int = 2
    # Plausibility of the quadrilateral.
    min_corner_angle_deg: float = 25.0
    max_corner_angle_deg: float = 155.0
    min_area_ratio: float = 0.3  # top region area / quad area
    max_area_ratio: float = 1.08
    # d(patch, nearest corner) / d(patch, second nearest) must be below.
    max_patch_corner_ratio: float = 0.6
    # Where the patch lies on the face, in face coordinates (s, t): the
    # fractions of the face along its x (corner 1 -> 0) and y (corner
    # 2 -> 1) edges. box.sdf puts the 0.07 m square at (0.145, 0.095) on the
    # 0.40 x 0.30 face: s in [0.775, 0.95], t in [0.70, 0.933]. This share
    # of the patch pixels, seen through the homography of the detected
    # corners, must be on that square, give or take ``patch_square_tol``
    # (object knowledge, not calibration).
    patch_square_in_face: tuple[tuple[float, float], tuple[float, float]] = (
        (0.775, 0.95),
        (0.70, 0.9333),
    )
    patch_square_tol: float = 0.04
    min_patch_on_square: float = 0.9
    # The region must keep this far from the image border (px).
    border_margin_px: int = 1


@dc.dataclass
class BoxDetection:
    """The result of :func:`detect_box_top`.

    ``corners`` (4, 2) are the pixels (u right, v down; integer values are
    pixel centres) of the top-face corners in the object-fixed order 0..3,
    ``centroid`` (2,) the image of the face centre. Both are NaN when
    ``valid`` is False. The rest is diagnostics: ``reason`` ("" when valid)
    says why the detection failed, the areas are in pixels, ``edge_support``
    is each side's fraction of its length with accepted edge points (side i
    runs from corner i to corner i + 1; in the final order once the patch
    is found), ``edge_rms_px`` the RMS residual of its line fit,
    ``patch_centroid`` the patch's pixel mean and ``patch_in_face`` the
    mean face coordinates (s, t) of its pixels (see
    :class:`BoxDetectionParams`). ``bounds`` (x0, y0, x1, y1), when
    valid, is the pixel box (half open, full image) of the top region
    and the quadrilateral: what :func:`box_search_window` grows into the
    next frame's search window. ``searched`` is "window" when the result
    came from the search window, "full" when from the full frame.
    """

    corners: np.ndarray
    centroid: np.ndarray
    valid: bool
    reason: str = ""
    top_area_px: float = 0.0
    quad_area_px: float = 0.0
    patch_area_px: float = 0.0
    patch_centroid: np.ndarray = dc.field(
        default_factory=lambda: np.full(2, np.nan)
    )
    patch_in_face: np.ndarray = dc.field(
        default_factory=lambda: np.full(2, np.nan)
    )
    edge_support: np.ndarray = dc.field(
        default_factory=lambda: np.zeros(NUM_CORNERS)
    )
    edge_rms_px: np.ndarray = dc.field(
        default_factory=lambda: np.full(NUM_CORNERS, np.nan)
    )
    bounds: roi.Window | None = None
    searched: str = "full"

    @staticmethod
    def invalid(reason: str, **diagnostics) -> BoxDetection:
        """An invalid detection (NaN corners) with the reason."""
        return BoxDetection(
            corners=np.full((NUM_CORNERS, 2), np.nan),
            centroid=np.full(2, np.nan),
            valid=False,
            reason=reason,
            **diagnostics,
        )


def quad_centroid(*, corners: np.ndarray) -> np.ndarray:
    """The intersection of the diagonals 0-2 and 1-3 of a quadrilateral:
    the image of the centre of the planar face it is the image of."""
    return intersect_lines(
        p1=corners[0],
        d1=corners[2] - corners[0],
        p2=corners[1],
        d2=corners[3] - corners[1],
    )


# The face's corners 0..3 in face coordinates (s, t): s along the box x,
# t along the box y, both from 0 to 1.
FACE_CORNERS_ST = np.array([[1, 1], [0, 1], [0, 0], [1, 0]], float)


def patch_face_coordinates(*, corners: np.ndarray, uv: np.ndarray):
    """The face coordinates (s, t) (N, 2) of pixels ``uv`` (N, 2) under the
    homography that takes the ordered ``corners`` (4, 2) to the unit
    square (corner 0 at (1, 1), corner 2 at (0, 0))."""
    H = cv2.getPerspectiveTransform(
        corners.astype(np.float32), FACE_CORNERS_ST.astype(np.float32)
    )
    uv = np.atleast_2d(np.asarray(uv, float))
    q = np.column_stack((uv, np.ones(len(uv)))) @ H.T
    return q[:, :2] / q[:, 2:]


def _check_quad(
    *,
    corners: np.ndarray,
    diagnostics: dict,
    image_size: tuple[int, int],
    params: BoxDetectionParams,
) -> None:
    """The plausibility of the refined quad (adds ``quad_area_px``)."""
    p = params
    width, height = image_size
    if np.any(diagnostics["edge_support"] < p.min_edge_support):
        raise Rejected(
            "an edge of the top has too little support", **diagnostics
        )
    if not is_convex(corners=corners):
        raise Rejected("quadrilateral not convex", **diagnostics)
    quad_area = abs(signed_area(polygon=corners))
    diagnostics["quad_area_px"] = quad_area
    angles = corner_angles_deg(corners=corners)
    if np.any(angles < p.min_corner_angle_deg) or np.any(
        angles > p.max_corner_angle_deg
    ):
        raise Rejected("implausible corner angles", **diagnostics)
    ratio = diagnostics["top_area_px"] / max(quad_area, 1e-9)
    if not (p.min_area_ratio <= ratio <= p.max_area_ratio):
        raise Rejected(
            "top region area does not match the quadrilateral", **diagnostics
        )
    if np.any(corners < -0.5) or np.any(
        corners > np.array([width - 0.5, height - 0.5])
    ):
        raise Rejected("a corner is outside the image", **diagnostics)


def _quad_window(
    *, corners: np.ndarray, image_size: tuple[int, int]
) -> roi.Window:
    """The pixels around the quadrilateral, clipped to the image."""
    width, height = image_size
    px0, py0 = np.maximum(np.floor(corners.min(axis=0)), 0).astype(int)
    px1, py1 = np.minimum(
        np.ceil(corners.max(axis=0)) + 1, [width, height]
    ).astype(int)
    return (int(px0), int(py0), int(px1), int(py1))


def _ordered_at_patch(
    *,
    corners: np.ndarray,
    region: TopRegion,
    image_size: tuple[int, int],
    diagnostics: dict,
    params: BoxDetectionParams,
) -> np.ndarray:
    """Step 7: the corners from the one at the patch, checked in face
    coordinates (adds the patch's diagnostics, rolls the sides').

    Raises:
        OutsideWindow: the quadrilateral leaves the searched window (whose
            magenta mask then lacks part of it).
    """
    p = params
    # The patch: magenta pixels inside the quadrilateral.
    quad = _quad_window(corners=corners, image_size=image_size)
    if not roi.contains(outer=region.window, inner=quad):
        raise OutsideWindow
    px0, py0, px1, py1 = quad
    offset = np.array([px0, py0])
    inside = np.zeros((py1 - py0, px1 - px0), np.uint8)
    cv2.fillConvexPoly(inside, np.round(corners - offset).astype(np.int32), 255)
    back = (-region.window[0], -region.window[1])
    magenta = roi.crop(
        image=region.magenta, window=roi.shift(window=quad, by=back)
    )
    patch = cv2.bitwise_and(magenta, inside)
    # Its pixels (u, v), row by row (as np.nonzero, far faster); their
    # count and sums are the patch's moments m00, m10 and m01.
    uv = cv2.findNonZero(patch)
    uv = np.zeros((0, 2), int) if uv is None else uv.reshape(-1, 2)
    patch_area = float(len(uv))
    diagnostics["patch_area_px"] = patch_area
    if patch_area < p.min_patch_area_px:
        raise Rejected("patch not seen", **diagnostics)
    patch_centroid = offset + uv.sum(axis=0) / patch_area
    diagnostics["patch_centroid"] = patch_centroid
    distance = np.linalg.norm(corners - patch_centroid, axis=1)
    order = np.argsort(distance)
    if distance[order[0]] > p.max_patch_corner_ratio * distance[order[1]]:
        raise Rejected("patch not clearly at one corner", **diagnostics)
    # Counter-clockwise on the screen (negative shoelace), from the patch.
    shift = -int(order[0])
    corners = np.roll(corners, shift, axis=0)
    for key in ("edge_support", "edge_rms_px"):
        diagnostics[key] = np.roll(diagnostics[key], shift)
    # The patch pixels, mapped to face coordinates by the homography of the
    # detected corners, must lie on the patch's square (a wrong corner or a
    # wrong edge moves them off it; a partly hidden patch does not).
    st = patch_face_coordinates(corners=corners, uv=uv + offset)
    diagnostics["patch_in_face"] = st.mean(axis=0)
    (s0, s1), (t0, t1) = p.patch_square_in_face
    tol = p.patch_square_tol
    on_square = (
        (st[:, 0] >= s0 - tol)
        & (st[:, 0] <= s1 + tol)
        & (st[:, 1] >= t0 - tol)
        & (st[:, 1] <= t1 + tol)
    )
    if on_square.mean() < p.min_patch_on_square:
        raise Rejected("patch not where it belongs on the face", **diagnostics)
    return corners


def _detect(
    *, rgb: np.ndarray, window: roi.Window | None, params: BoxDetectionParams
) -> BoxDetection:
    """:func:`detect_box_top` on the full frame or in ``window``.

    Raises:
        OutsideWindow: the window may have cut the top.
    """
    p = params
    image_size = (rgb.shape[1], rgb.shape[0])
    try:
        region = top_region(rgb=rgb, window=window, params=p)
        corners = initial_quad(
            hull=region.hull, contour=region.contour.astype(float), params=p
        )
        if corners is None:
            raise Rejected(
                "no quadrilateral in the hull", top_area_px=region.area
            )
        corners, support, rms = refined_corners(
            rgb=rgb,
            box=region.box,
            top_area=region.area,
            corners=corners,
            params=p,
        )
        diagnostics = dict(
            top_area_px=region.area, edge_support=support, edge_rms_px=rms
        )
        _check_quad(
            corners=corners,
            diagnostics=diagnostics,
            image_size=image_size,
            params=p,
        )
        corners = _ordered_at_patch(
            corners=corners,
            region=region,
            image_size=image_size,
            diagnostics=diagnostics,
            params=p,
        )
    except Rejected as rejected:
        return BoxDetection.invalid(rejected.reason, **rejected.diagnostics)
    quad = _quad_window(corners=corners, image_size=image_size)
    bounds = (
        min(region.box[0], quad[0]),
        min(region.box[1], quad[1]),
        max(region.box[2], quad[2]),
        max(region.box[3], quad[3]),
    )
    return BoxDetection(
        corners=corners,
        centroid=quad_centroid(corners=corners),
        valid=True,
        bounds=bounds,
        searched="full" if window is None else "window",
        **diagnostics,
    )


def detect_box_top(
    *,
    rgb: np.ndarray,
    params: BoxDetectionParams | None = None,
    roi: roi.Window | None = None,
) -> BoxDetection:
    """Detects the box's top face in an RGB image (H, W, 3) uint8.

    See the module docstring for the method. Returns a
    :class:`BoxDetection`; its ``corners`` are in the object-fixed order
    (corner 0 at the magenta patch, then counter-clockwise seen from
    above) and its ``centroid`` is the intersection of the diagonals.

    ``roi``, a search window (x0, y0, x1, y1) of the full image (see
    :func:`box_search_window`), restricts the segmentation to that part
    of the image. Its result is taken only when it is valid and no
    top-coloured component, nor the quadrilateral, comes near the
    window's inner edges; it is then the full frame's result (see
    :mod:`push_servo.perception.box_region` for the one exception, a
    second top-coloured blob outside the window). Otherwise the full
    frame is searched. Pixel coordinates are always the full image's.
    """
    p = BoxDetectionParams() if params is None else params
    rgb = as_rgb(rgb)
    if roi is not None:
        try:
            detection = _detect(rgb=rgb, window=tuple(roi), params=p)
        except OutsideWindow:
            detection = None
        if detection is not None and detection.valid:
            return detection
    return _detect(rgb=rgb, window=None, params=p)
