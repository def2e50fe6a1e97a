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
4. **A first quadrilateral from the convex hull** (:func:`_initial_quad`):
   ``cv2.approxPolyDP`` on the hull of the region. The hull bridges
   notches cut by occluders in an edge. When an occluder hides a corner the
   polygon has more than four sides; four of them are the (partly visible)
   box edges, chosen as the convex quad that contains the hull, has nearly
   parallel opposite sides and needs the least hidden area; intersecting
   their lines recovers the hidden corner.
5. **Sub-pixel edges** (:func:`edge_offsets`): along each side, short
   colour profiles across the edge (one per pixel, the side's ends trimmed)
   are read with bilinear interpolation. Each profile is turned into a
   coverage fraction a(s) by projecting its colours onto the segment
   between its own inner (top) and outer (background) colour, so the edge
   is found against any background (table, the box's dark side, an arm).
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
import itertools

import cv2
import numpy as np

NUM_CORNERS = 4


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
    # Choosing the box edges among the hull's sides (see _initial_quad):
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
    :class:`BoxDetectionParams`).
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


def as_rgb(image: np.ndarray) -> np.ndarray:
    """A contiguous (H, W, 3) uint8 RGB array of an RGB or RGBA array
    (``cv2.cvtColor`` drops alpha much faster than a strided copy)."""
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_RGBA2RGB)
    return np.ascontiguousarray(image[:, :, :3])


def colour_mask(*, hsv: np.ndarray, hue: tuple[int, int], params) -> np.ndarray:
    """The uint8 mask (0/255) of the pixels of ``hsv`` in a hue band with
    at least ``params.min_saturation`` and ``params.min_value``."""
    lo = np.array([hue[0], params.min_saturation, params.min_value], np.uint8)
    hi = np.array([hue[1], 255, 255], np.uint8)
    return cv2.inRange(hsv, lo, hi)


def _classify(*, colours: np.ndarray, hue, params) -> np.ndarray:
    """Whether each RGB colour (N, 3) is in a hue band (the mask test)."""
    rgb = np.clip(colours, 0, 255).astype(np.uint8).reshape(-1, 1, 3)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).reshape(-1, 3)
    return (
        (hsv[:, 0] >= hue[0])
        & (hsv[:, 0] <= hue[1])
        & (hsv[:, 1] >= params.min_saturation)
        & (hsv[:, 2] >= params.min_value)
    )


def edge_offsets(
    *,
    rgbf: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    half: float,
    step: float,
    inside_hue,
    outside_hues,
    params,
    min_contrast: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel edge positions along profiles across an edge.

    For each point p_i (N, 2) with its unit normal n_i pointing from the
    inside region to the outside, the colour profile c(s) = I(p_i + s n_i),
    s in [-half, half], is read from ``rgbf`` (float32 RGB) by bilinear
    interpolation. With c_in and c_out the mean colours of its inner and
    outer ends (one pixel each), the coverage a(s) is the projection of
    c(s) - c_out onto c_in - c_out, clipped to [0, 1]; the edge offset is
    s0 = integral(a) - half, exact for a step edge blurred symmetrically.

    Returns (offsets (N,), ok (N,) bool). A profile is ok if c_in is in
    ``inside_hue``, c_out is in none of ``outside_hues``, their contrast
    is at least ``min_contrast`` and s0 is clear of the profile's ends.
    """
    s = np.arange(-half, half + 1e-9, step)
    xy = points[:, None, :] + s[None, :, None] * normals[:, None, :]
    maps = xy.astype(np.float32)
    prof = cv2.remap(
        rgbf,
        np.ascontiguousarray(maps[..., 0]),
        np.ascontiguousarray(maps[..., 1]),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=(0, 0, 0),
    )  # (N, M, 3)
    k = max(1, int(round(1.0 / step)))
    c_in = prof[:, :k].mean(axis=1)
    c_out = prof[:, -k:].mean(axis=1)
    d = c_in - c_out
    d2 = np.einsum("ij,ij->i", d, d)
    ok = d2 >= min_contrast**2
    a = np.einsum("imc,ic->im", prof - c_out[:, None, :], d)
    a = np.clip(a / np.maximum(d2, 1e-9)[:, None], 0.0, 1.0)
    integral = step * (a.sum(axis=1) - 0.5 * (a[:, 0] + a[:, -1]))
    s0 = integral - half
    ok &= np.abs(s0) < half - 1.0
    ok &= _classify(colours=c_in, hue=inside_hue, params=params)
    for hue in outside_hues:
        ok &= ~_classify(colours=c_out, hue=hue, params=params)
    return s0, ok


def _fit_line(points: np.ndarray, max_residual: float):
    """Robust line through (N, 2) points: (point, unit direction, rms)."""
    pts = points.astype(np.float32)
    vx, vy, x0, y0 = cv2.fitLine(pts, cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
    direction = np.array([vx, vy], float)
    origin = np.array([x0, y0], float)
    normal = np.array([-direction[1], direction[0]])
    residual = (points - origin) @ normal
    keep = np.abs(residual) <= max_residual
    if keep.sum() >= 2:
        pts = points[keep]
        origin = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - origin, full_matrices=False)
        direction = vt[0]
        normal = np.array([-direction[1], direction[0]])
        residual = (pts - origin) @ normal
    rms = float(np.sqrt(np.mean(residual**2))) if len(residual) else np.nan
    return origin, direction, rms, int(keep.sum())


def intersect_lines(*, p1, d1, p2, d2) -> np.ndarray:
    """The intersection of the lines p1 + t d1 and p2 + s d2 (NaN if
    parallel)."""
    A = np.column_stack([d1, -d2])
    if abs(np.linalg.det(A)) < 1e-12:
        return np.full(2, np.nan)
    t, _ = np.linalg.solve(A, np.asarray(p2, float) - np.asarray(p1, float))
    return np.asarray(p1, float) + t * np.asarray(d1, float)


def signed_area(*, polygon: np.ndarray) -> float:
    """The shoelace area of a polygon (N, 2) in (u, v) pixel coordinates.

    Negative when the vertices run counter-clockwise on the screen (v
    points down).
    """
    u, v = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(u * np.roll(v, -1) - np.roll(u, -1) * v))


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
    q = np.c_[uv, np.ones(len(uv))] @ H.T
    return q[:, :2] / q[:, 2:]


def _erode_runs(ok: np.ndarray, k: int) -> np.ndarray:
    """Drops the k samples at both ends of every run of accepted profiles
    (near an occluder's boundary the profile mixes three colours)."""
    if k <= 0 or len(ok) == 0:
        return ok
    kernel = np.ones((1, 2 * k + 1), np.uint8)
    row = ok.astype(np.uint8)[None, :]
    return cv2.erode(row, kernel, borderType=cv2.BORDER_REPLICATE)[0] > 0


def _side_support(
    *, poly: np.ndarray, contour: np.ndarray, tol: float
) -> np.ndarray:
    """For each side of ``poly`` (k, 2), the number of region contour
    points (N, 2) within ``tol`` px of it (between its ends)."""
    support = np.zeros(len(poly))
    for j in range(len(poly)):
        a, b = poly[j], poly[(j + 1) % len(poly)]
        d = b - a
        length = np.linalg.norm(d)
        if length < 1e-9:
            continue
        d = d / length
        rel = contour - a
        t = rel @ d
        dist = np.abs(rel @ np.array([-d[1], d[0]]))
        support[j] = np.count_nonzero((dist <= tol) & (t >= 0) & (t <= length))
    return support


def _quad_from_sides(poly: np.ndarray, sides) -> np.ndarray | None:
    """Corners from the lines of four sides of ``poly`` (cyclic order)."""
    nxt = np.roll(poly, -1, axis=0)
    corners = []
    for i in range(NUM_CORNERS):
        a, b = sides[i - 1], sides[i]
        corners.append(
            intersect_lines(
                p1=poly[a], d1=nxt[a] - poly[a], p2=poly[b], d2=nxt[b] - poly[b]
            )
        )
    corners = np.array(corners)
    if not np.all(np.isfinite(corners)) or not _is_convex(corners):
        return None
    return corners


def _contains(corners: np.ndarray, points: np.ndarray, tol: float) -> bool:
    """Whether all points are inside the convex quad, up to ``tol`` px."""
    centre = corners.mean(axis=0)
    for i in range(NUM_CORNERS):
        a, b = corners[i], corners[(i + 1) % NUM_CORNERS]
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([-d[1], d[0]])
        if n @ (centre - a) < 0:
            n = -n
        if np.min((points - a) @ n) < -tol:
            return False
    return True


def _max_opposite_angle_deg(corners: np.ndarray) -> float:
    e = np.roll(corners, -1, axis=0) - corners
    e = e / np.linalg.norm(e, axis=1)[:, None]
    angles = [
        np.rad2deg(np.arccos(np.clip(abs(e[i] @ e[i + 2]), 0, 1)))
        for i in (0, 1)
    ]
    return float(max(angles))


def _select_quad(
    *,
    poly: np.ndarray,
    hull: np.ndarray,
    contour: np.ndarray,
    contain_tol: float,
    params: BoxDetectionParams,
):
    """The best four sides of the k-gon ``poly``: (corners, parallel) or
    None (see :func:`_initial_quad`)."""
    p = params
    support = _side_support(poly=poly, contour=contour, tol=p.side_tol_px)
    candidates = np.argsort(support)[::-1][: p.max_candidate_sides]
    best = None
    for sides in itertools.combinations(sorted(candidates), NUM_CORNERS):
        corners = _quad_from_sides(poly, sides)
        if corners is None or not _contains(corners, hull, contain_tol):
            continue
        parallel = _max_opposite_angle_deg(corners) <= p.max_opposite_angle_deg
        key = (parallel, -abs(signed_area(polygon=corners)))
        if best is None or key > best[0]:
            best = (key, corners)
    return None if best is None else (best[1], best[0][0])


def _initial_quad(
    *, hull: np.ndarray, contour: np.ndarray, params: BoxDetectionParams
) -> np.ndarray | None:
    """Four corners from the convex hull (M, 2) of the top region.

    ``cv2.approxPolyDP`` turns the hull into a k-gon. Four of its sides are
    the box edges; more appear when an occluder has cut the region's
    outline. Every choice of four sides (in cyclic order; at most
    ``max_candidate_sides`` sides, those with the most region contour
    along them) whose lines make a convex quad containing the hull is a
    candidate. The candidates whose opposite sides are nearly parallel (a
    rectangle seen from afar) are preferred, and among them the smallest:
    the one that needs the least hidden area to explain the region (the
    true quad adds only the corner the occluder hides; a quad that takes
    the occluder's edge for a box edge must grow past the region on the
    other side). Intersecting the lines recovers a corner hidden by the
    occluder. The tolerances ``approx_epsilons`` are tried in turn (a
    coarse one merges a short cut into a neighbouring side) until a
    candidate with parallel opposite sides is found.
    """
    p = params
    perimeter = cv2.arcLength(hull.astype(np.float32), True)
    fallback = None
    for epsilon in p.approx_epsilons:
        poly = cv2.approxPolyDP(
            hull.astype(np.float32), epsilon * perimeter, True
        ).reshape(-1, 2)
        if len(poly) < NUM_CORNERS:
            continue
        # The sides of the k-gon are chords of the hull, off it by up to
        # the approxPolyDP tolerance.
        contain_tol = epsilon * perimeter + p.side_tol_px
        best = _select_quad(
            poly=poly.astype(float),
            hull=hull,
            contour=contour,
            contain_tol=contain_tol,
            params=p,
        )
        if best is None:
            continue
        corners, parallel = best
        if parallel:
            return corners
        if fallback is None:
            fallback = corners
    return fallback


def _corner_angles_deg(corners: np.ndarray) -> np.ndarray:
    prev = np.roll(corners, 1, axis=0) - corners
    nxt = np.roll(corners, -1, axis=0) - corners
    cos = np.einsum("ij,ij->i", prev, nxt) / (
        np.linalg.norm(prev, axis=1) * np.linalg.norm(nxt, axis=1)
    )
    return np.rad2deg(np.arccos(np.clip(cos, -1, 1)))


def _is_convex(corners: np.ndarray) -> bool:
    e = np.roll(corners, -1, axis=0) - corners
    f = np.roll(e, -1, axis=0)
    cross = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
    return bool(np.all(cross > 0) or np.all(cross < 0))


def detect_box_top(
    *, rgb: np.ndarray, params: BoxDetectionParams | None = None
) -> BoxDetection:
    """Detects the box's top face in an RGB image (H, W, 3) uint8.

    See the module docstring for the method. Returns a
    :class:`BoxDetection`; its ``corners`` are in the object-fixed order
    (corner 0 at the magenta patch, then counter-clockwise seen from
    above) and its ``centroid`` is the intersection of the diagonals.
    """
    p = BoxDetectionParams() if params is None else params
    rgb = as_rgb(rgb)
    height, width = rgb.shape[:2]
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    yellow = colour_mask(hsv=hsv, hue=p.top_hue, params=p)
    magenta = colour_mask(hsv=hsv, hue=p.patch_hue, params=p)
    top = cv2.bitwise_or(yellow, magenta)
    top = cv2.morphologyEx(
        top, cv2.MORPH_CLOSE, np.ones((p.close_px, p.close_px), np.uint8)
    )
    top = cv2.morphologyEx(
        top, cv2.MORPH_OPEN, np.ones((p.open_px, p.open_px), np.uint8)
    )

    n, labels, stats, _ = cv2.connectedComponentsWithStats(top, connectivity=8)
    if n <= 1:
        return BoxDetection.invalid("no top-coloured region")
    areas = stats[1:, cv2.CC_STAT_AREA]
    largest = float(areas.max())
    if largest < p.min_top_area_px:
        return BoxDetection.invalid("top region too small", top_area_px=largest)
    keep = 1 + np.flatnonzero(areas >= p.min_component_fraction * largest)
    top_area = float(areas[keep - 1].sum())
    x0 = stats[keep, cv2.CC_STAT_LEFT].min()
    y0 = stats[keep, cv2.CC_STAT_TOP].min()
    x1 = (stats[keep, cv2.CC_STAT_LEFT] + stats[keep, cv2.CC_STAT_WIDTH]).max()
    y1 = (stats[keep, cv2.CC_STAT_TOP] + stats[keep, cv2.CC_STAT_HEIGHT]).max()
    m = p.border_margin_px
    if x0 < m or y0 < m or x1 > width - m or y1 > height - m:
        return BoxDetection.invalid(
            "top region touches the image border", top_area_px=top_area
        )
    # The work from here on is on the region's bounding box.
    region = np.isin(labels[y0:y1, x0:x1], keep).astype(np.uint8) * 255
    contours, _ = cv2.findContours(
        region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE, offset=(x0, y0)
    )
    contour = np.concatenate(contours).reshape(-1, 2)
    hull = cv2.convexHull(contour).reshape(-1, 2)
    corners = _initial_quad(hull=hull, contour=contour.astype(float), params=p)
    if corners is None:
        return BoxDetection.invalid(
            "no quadrilateral in the hull", top_area_px=top_area
        )

    # The colour profiles are read from a float copy of the part of the
    # image around the region and the first quad (outside it: black, which
    # is never top-coloured, so no edge point comes from there).
    margin = int(np.ceil(p.profile_half_px)) + 8
    low = np.floor(np.minimum(corners.min(axis=0), [x0, y0])) - margin
    high = np.ceil(np.maximum(corners.max(axis=0), [x1, y1])) + margin
    rx0, ry0 = np.maximum(low, 0).astype(int)
    rx1, ry1 = np.minimum(high, [width, height]).astype(int)
    roi_origin = np.array([rx0, ry0], float)
    rgbf = rgb[ry0:ry1, rx0:rx1].astype(np.float32)
    support = np.zeros(NUM_CORNERS)
    rms = np.full(NUM_CORNERS, np.nan)
    for _ in range(p.refine_iterations):
        if signed_area(polygon=corners) > 0:
            corners = corners[::-1].copy()
        centre = corners.mean(axis=0)
        # The profiles of the four sides, read in one go.
        sides = []
        for i in range(NUM_CORNERS):
            a, b = corners[i], corners[(i + 1) % NUM_CORNERS]
            length = float(np.linalg.norm(b - a))
            direction = (b - a) / max(length, 1e-9)
            normal = np.array([-direction[1], direction[0]])
            if normal @ (0.5 * (a + b) - centre) < 0:
                normal = -normal
            num = max(int(length * (1 - 2 * p.edge_trim)), 2)
            t = np.linspace(p.edge_trim, 1 - p.edge_trim, num)
            sides.append((a + t[:, None] * (b - a), normal, length))
        points = np.concatenate([pts for pts, _, _ in sides])
        normals = np.concatenate(
            [np.broadcast_to(n, pts.shape) for pts, n, _ in sides]
        )
        s0_all, ok_all = edge_offsets(
            rgbf=rgbf,
            points=points - roi_origin,
            normals=normals,
            half=p.profile_half_px,
            step=p.profile_step_px,
            inside_hue=p.top_hue,
            outside_hues=(p.top_hue, p.patch_hue),
            params=p,
            min_contrast=p.min_contrast,
        )
        lines = []
        start = 0
        for i, (pts, normal, length) in enumerate(sides):
            s0 = s0_all[start : start + len(pts)]
            ok = _erode_runs(
                ok_all[start : start + len(pts)], p.edge_erode_samples
            )
            start += len(pts)
            edge = pts[ok] + s0[ok, None] * normal
            if len(edge) < 2:
                support[i] = 0.0
                lines.append(None)
                continue
            point, d, rms[i], used = _fit_line(edge, p.max_residual_px)
            support[i] = used / max(length, 1e-9)
            lines.append((point, d))
        if any(line is None for line in lines):
            return BoxDetection.invalid(
                "an edge of the top is not seen",
                top_area_px=top_area,
                edge_support=support,
            )
        new = []
        for i in range(NUM_CORNERS):
            (pa, da), (pb, db) = lines[i - 1], lines[i]
            new.append(intersect_lines(p1=pa, d1=da, p2=pb, d2=db))
        corners = np.array(new)
        if not np.all(np.isfinite(corners)):
            return BoxDetection.invalid(
                "parallel edges", top_area_px=top_area, edge_support=support
            )

    diagnostics = dict(
        top_area_px=top_area, edge_support=support, edge_rms_px=rms
    )
    if np.any(support < p.min_edge_support):
        return BoxDetection.invalid(
            "an edge of the top has too little support", **diagnostics
        )
    if not _is_convex(corners):
        return BoxDetection.invalid("quadrilateral not convex", **diagnostics)
    quad_area = abs(signed_area(polygon=corners))
    diagnostics["quad_area_px"] = quad_area
    angles = _corner_angles_deg(corners)
    if np.any(angles < p.min_corner_angle_deg) or np.any(
        angles > p.max_corner_angle_deg
    ):
        return BoxDetection.invalid("implausible corner angles", **diagnostics)
    ratio = top_area / max(quad_area, 1e-9)
    if not (p.min_area_ratio <= ratio <= p.max_area_ratio):
        return BoxDetection.invalid(
            "top region area does not match the quadrilateral", **diagnostics
        )
    if np.any(corners < -0.5) or np.any(
        corners > np.array([width - 0.5, height - 0.5])
    ):
        return BoxDetection.invalid(
            "a corner is outside the image", **diagnostics
        )

    # The patch: magenta pixels inside the quadrilateral.
    px0, py0 = np.maximum(np.floor(corners.min(axis=0)), 0).astype(int)
    px1, py1 = np.minimum(
        np.ceil(corners.max(axis=0)) + 1, [width, height]
    ).astype(int)
    offset = np.array([px0, py0])
    inside = np.zeros((py1 - py0, px1 - px0), np.uint8)
    cv2.fillConvexPoly(inside, np.round(corners - offset).astype(np.int32), 255)
    patch = cv2.bitwise_and(magenta[py0:py1, px0:px1], inside)
    moments = cv2.moments(patch, binaryImage=True)
    patch_area = float(moments["m00"])
    diagnostics["patch_area_px"] = patch_area
    if patch_area < p.min_patch_area_px:
        return BoxDetection.invalid("patch not seen", **diagnostics)
    patch_centroid = offset + np.array(
        [moments["m10"] / patch_area, moments["m01"] / patch_area]
    )
    diagnostics["patch_centroid"] = patch_centroid
    distance = np.linalg.norm(corners - patch_centroid, axis=1)
    order = np.argsort(distance)
    if distance[order[0]] > p.max_patch_corner_ratio * distance[order[1]]:
        return BoxDetection.invalid(
            "patch not clearly at one corner", **diagnostics
        )
    # Counter-clockwise on the screen (negative shoelace), from the patch.
    shift = -int(order[0])
    corners = np.roll(corners, shift, axis=0)
    for key in ("edge_support", "edge_rms_px"):
        diagnostics[key] = np.roll(diagnostics[key], shift)
    # The patch pixels, mapped to face coordinates by the homography of the
    # detected corners, must lie on the patch's square (a wrong corner or a
    # wrong edge moves them off it; a partly hidden patch does not).
    v, u = np.nonzero(patch)
    st = patch_face_coordinates(corners=corners, uv=np.c_[u, v] + offset)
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
        return BoxDetection.invalid(
            "patch not where it belongs on the face", **diagnostics
        )
    return BoxDetection(
        corners=corners,
        centroid=quad_centroid(corners=corners),
        valid=True,
        **diagnostics,
    )
