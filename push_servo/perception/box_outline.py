"""The outline of the box top in the image: four sides, then four lines.

The geometric steps of :func:`box_detection.detect_box_top` (see its
module docstring): a first quadrilateral from the convex hull of the top
region (:func:`initial_quad`, step 4), sub-pixel edge points along its
sides from colour profiles (:func:`edge_offsets`, step 5) and robust
lines through them (:func:`fit_edges`, :func:`fit_line`, step 6), both
run by :func:`refined_corners`, with the polygon helpers they use.
``params`` is a ``BoxDetectionParams``.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from push_servo.perception.box_detection import BoxDetectionParams

NUM_CORNERS = 4


class Rejected(Exception):
    """A step's verdict that the image shows no valid box top: ``reason``
    and the diagnostics so far (fields of ``BoxDetection``)."""

    def __init__(self, reason: str, **diagnostics):
        super().__init__(reason)
        self.reason = reason
        self.diagnostics = diagnostics


def _next(a: np.ndarray, axis: int = 0) -> np.ndarray:
    """``np.roll(a, -1, axis)`` (the same values, without its overhead):
    the next vertex of each vertex (``axis`` 1: of each polygon of a
    stack)."""
    if axis == 1:
        return np.concatenate((a[:, 1:], a[:, :1]), axis=1)
    return np.concatenate((a[1:], a[:1]))


def _prev(a: np.ndarray) -> np.ndarray:
    """``np.roll(a, 1, axis=0)``: the previous vertex of each vertex."""
    return np.concatenate((a[-1:], a[:-1]))


def intersect_lines(*, p1, d1, p2, d2) -> np.ndarray:
    """The intersection of the lines p1 + t d1 and p2 + s d2 (NaN if
    parallel). Each argument is a point or direction (2,), or a stack of
    them (..., 2): then each pair of lines meets in one batched solve."""
    p1, d1, p2, d2 = (np.asarray(x, float) for x in (p1, d1, p2, d2))
    A = np.stack((d1, -d2), axis=-1)  # Rows u, v; columns t, s.
    # The determinant only tells parallel lines; its 2x2 formula differs
    # from LAPACK's LU product by round-off, far from the threshold.
    det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
    parallel = np.abs(det) < 1e-12
    if parallel.any():  # Solved as the identity, then NaN.
        A = np.where(parallel[..., None, None], np.eye(2), A)
    t = np.linalg.solve(A, (p2 - p1)[..., None])[..., :1, 0]
    return np.where(parallel[..., None], np.nan, p1 + t * d1)


def signed_area(*, polygon: np.ndarray) -> float:
    """The shoelace area of a polygon (N, 2) in (u, v) pixel coordinates.

    Negative when the vertices run counter-clockwise on the screen (v
    points down).
    """
    u, v = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(u * _next(v) - _next(u) * v))


def is_convex(*, corners: np.ndarray) -> bool:
    return bool(_convex_quads(np.asarray(corners)[None])[0])


def corner_angles_deg(*, corners: np.ndarray) -> np.ndarray:
    prev = _prev(corners) - corners
    nxt = _next(corners) - corners
    cos = np.einsum("ij,ij->i", prev, nxt) / (
        np.linalg.norm(prev, axis=1) * np.linalg.norm(nxt, axis=1)
    )
    return np.rad2deg(np.arccos(np.clip(cos, -1, 1)))


def _side_support(
    *, poly: np.ndarray, contour: np.ndarray, tol: float
) -> np.ndarray:
    """For each side of ``poly`` (k, 2), the number of region contour
    points (N, 2) within ``tol`` px of it (between its ends); all sides at
    once."""
    sides = _next(poly) - poly
    lengths = np.linalg.norm(sides, axis=1)
    seen = lengths >= 1e-9  # A side of no length supports nothing.
    d = sides / np.where(seen, lengths, 1.0)[:, None]
    perp = np.column_stack((-d[:, 1], d[:, 0]))
    rel = contour[None] - poly[:, None]  # (k, N, 2)
    t = (rel @ d[:, :, None])[..., 0]
    dist = np.abs((rel @ perp[:, :, None])[..., 0])
    near = (dist <= tol) & (t >= 0) & (t <= lengths[:, None])
    return np.where(seen, np.count_nonzero(near, axis=1), 0).astype(float)


def _quads_from_sides(poly: np.ndarray, sides: np.ndarray) -> np.ndarray:
    """Corners (C, 4, 2) from the lines of the sides (C, 4) of ``poly``
    (four per quad, in cyclic order; side j runs from vertex j to j + 1):
    corner i where side ``sides[:, i - 1]`` meets side ``sides[:, i]``
    (NaN if they are parallel)."""
    edges = _next(poly) - poly
    before = sides[:, [-1, 0, 1, 2]]
    return intersect_lines(
        p1=poly[before], d1=edges[before], p2=poly[sides], d2=edges[sides]
    )


def _convex_quads(corners: np.ndarray) -> np.ndarray:
    """Which of the polygons (C, k, 2) are convex (C,): every turn from a
    side to the next has the same sense."""
    e = _next(corners, axis=1) - corners
    f = _next(e, axis=1)
    cross = e[..., 0] * f[..., 1] - e[..., 1] * f[..., 0]
    return (cross > 0).all(axis=1) | (cross < 0).all(axis=1)


def _contains(corners: np.ndarray, points: np.ndarray, tol: float) -> bool:
    """Whether all points are inside the convex quad, up to ``tol`` px."""
    sides = _next(corners) - corners
    d = sides / np.linalg.norm(sides, axis=1)[:, None]
    n = np.column_stack((-d[:, 1], d[:, 0]))
    # Each side's normal towards the centre.
    inward = np.sum(n * (corners.mean(axis=0) - corners), axis=1)
    n[inward < 0] *= -1
    rel = points[None] - corners[:, None]  # (4, M, 2)
    return bool(np.all((rel @ n[:, :, None]).min(axis=1) >= -tol))


def _max_opposite_angle_deg(corners: np.ndarray) -> np.ndarray:
    """The larger angle between opposite sides of each quad (C, 4, 2)
    (C,)."""
    e = _next(corners, axis=1) - corners
    e = e / np.linalg.norm(e, axis=2)[..., None]
    cos = np.abs(np.sum(e[:, :2] * e[:, 2:], axis=2))
    return np.rad2deg(np.arccos(np.clip(cos, 0, 1))).max(axis=1)


def _abs_areas(corners: np.ndarray) -> np.ndarray:
    """The areas of the quads (C, 4, 2) (C,) (:func:`signed_area`)."""
    u, v = corners[..., 0], corners[..., 1]
    nu, nv = _next(u, axis=1), _next(v, axis=1)
    return np.abs(0.5 * np.sum(u * nv - nu * v, axis=1))


def _select_quad(
    *,
    poly: np.ndarray,
    hull: np.ndarray,
    contour: np.ndarray,
    contain_tol: float,
    params: BoxDetectionParams,
):
    """The best four sides of the k-gon ``poly``: (corners, parallel) or
    None (see :func:`initial_quad`)."""
    p = params
    support = _side_support(poly=poly, contour=contour, tol=p.side_tol_px)
    candidates = np.argsort(support)[::-1][: p.max_candidate_sides]
    combos = itertools.combinations(sorted(candidates), NUM_CORNERS)
    sides = np.array(list(combos), int).reshape(-1, NUM_CORNERS)
    quads = _quads_from_sides(poly, sides)
    quads = quads[np.isfinite(quads).all(axis=(1, 2)) & _convex_quads(quads)]
    parallel = _max_opposite_angle_deg(quads) <= p.max_opposite_angle_deg
    areas = _abs_areas(quads)
    keys = list(zip(parallel.tolist(), (-areas).tolist(), strict=True))
    # The best key first (a stable sort: among equals, the first
    # combination), the first quad that contains the hull wins.
    for i in sorted(range(len(quads)), key=keys.__getitem__, reverse=True):
        if _contains(quads[i], hull, contain_tol):
            return quads[i], keys[i][0]
    return None


def initial_quad(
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


def _classify(*, colours: np.ndarray, hues, params) -> list[np.ndarray]:
    """Whether each RGB colour (N, 3) is in each hue band of ``hues`` (the
    mask test), one (N,) bool array per band."""
    rgb = np.clip(colours, 0, 255).astype(np.uint8).reshape(-1, 1, 3)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).reshape(-1, 3)
    strong = (hsv[:, 1] >= params.min_saturation) & (
        hsv[:, 2] >= params.min_value
    )
    return [(hsv[:, 0] >= h[0]) & (hsv[:, 0] <= h[1]) & strong for h in hues]


def _samples_mean(prof: np.ndarray) -> np.ndarray:
    """``prof.mean(axis=1)`` of colour profiles (N, k, 3): the same sums,
    sample after sample, without the strided reduction's overhead."""
    total = prof[:, 0].copy()
    for j in range(1, prof.shape[1]):
        total += prof[:, j]
    return total / prof.shape[1]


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
    # The sample positions (N, M), u and v.
    map_u, map_v = (
        (points[:, c, None] + s * normals[:, c, None]).astype(np.float32)
        for c in (0, 1)
    )
    prof = cv2.remap(
        rgbf,
        map_u,
        map_v,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=(0, 0, 0),
    )  # (N, M, 3)
    k = max(1, int(round(1.0 / step)))
    c_in = _samples_mean(prof[:, :k])
    c_out = _samples_mean(prof[:, -k:])
    d = c_in - c_out
    d2 = np.einsum("ij,ij->i", d, d)
    ok = d2 >= min_contrast**2
    prof -= c_out[:, None, :]  # In place: c(s) - c_out.
    a = np.einsum("imc,ic->im", prof, d)
    a = np.clip(a / np.maximum(d2, 1e-9)[:, None], 0.0, 1.0)
    integral = step * (a.sum(axis=1) - 0.5 * (a[:, 0] + a[:, -1]))
    s0 = integral - half
    ok &= np.abs(s0) < half - 1.0
    # Both ends' colours in one conversion: the inner ones, then the outer.
    n = len(points)
    inside, *outside = _classify(
        colours=np.concatenate((c_in, c_out)),
        hues=(inside_hue, *outside_hues),
        params=params,
    )
    ok &= inside[:n]
    for band in outside:
        ok &= ~band[n:]
    return s0, ok


def erode_runs(*, ok: np.ndarray, k: int) -> np.ndarray:
    """Drops the k samples at both ends of every run of accepted profiles
    (near an occluder's boundary the profile mixes three colours), along
    ``ok`` (N,) or along each row of ``ok`` (R, N)."""
    if k <= 0 or ok.size == 0:
        return ok
    kernel = np.ones((1, 2 * k + 1), np.uint8)
    rows = np.atleast_2d(ok).astype(np.uint8)
    eroded = cv2.erode(rows, kernel, borderType=cv2.BORDER_REPLICATE) > 0
    return eroded.reshape(ok.shape)


def _erode_sides(*, ok: np.ndarray, nums: np.ndarray, k: int) -> np.ndarray:
    """:func:`erode_runs` on each side's part of ``ok`` (the sides' samples
    one after the other, ``nums`` per side), in one call: each side in a
    row, padded with accepted samples (the erosion takes a minimum, so they
    change nothing, as the border's replicated samples do)."""
    filled = np.arange(nums.max()) < nums[:, None]
    rows = np.ones(filled.shape, bool)
    rows[filled] = ok
    return erode_runs(ok=rows, k=k)[filled]


def fit_line(*, points: np.ndarray, max_residual: float):
    """Robust line through (N, 2) points: (point, unit direction, rms,
    number of points kept). The means are sums over counts (np.mean's
    overhead is most of its cost on these few points)."""
    pts = points.astype(np.float32)
    line = cv2.fitLine(pts, cv2.DIST_HUBER, 0, 0.01, 0.01)[:, 0]
    direction, origin = line[:2].astype(float), line[2:].astype(float)
    normal = np.array([-direction[1], direction[0]])
    residual = (points - origin) @ normal
    keep = np.abs(residual) <= max_residual
    used = int(np.count_nonzero(keep))
    if used >= 2:
        pts = points[keep]
        origin = pts.sum(axis=0) / used
        centred = pts - origin
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        direction = vt[0]
        normal = np.array([-direction[1], direction[0]])
        residual = centred @ normal
    n = len(residual)
    rms = float(np.sqrt((residual**2).sum() / n)) if n else np.nan
    return origin, direction, rms, used


def fit_edges(*, rgbf: np.ndarray, roi_origin: np.ndarray, corners, params):
    """One pass of sub-pixel edges along the four sides of ``corners``
    (ordered counter-clockwise on the screen) and robust lines through
    them (steps 5 and 6 of ``box_detection``).

    ``rgbf`` is the float RGB image part whose pixel (0, 0) is at
    ``roi_origin``. Returns (lines, support, rms): per side i (corner i to
    corner i + 1) the line (point, unit direction) or None when fewer than
    two edge points are found, its fraction of the side's length with
    accepted edge points, and the RMS residual of its fit.
    """
    p = params
    support = np.zeros(NUM_CORNERS)
    rms = np.full(NUM_CORNERS, np.nan)
    # Side i runs from corner i to corner i + 1; its unit normal outwards.
    ends = _next(corners)
    sides = ends - corners
    lengths = np.linalg.norm(sides, axis=1)
    directions = sides / np.maximum(lengths, 1e-9)[:, None]
    normals = np.column_stack((-directions[:, 1], directions[:, 0]))
    middles = 0.5 * (corners + ends) - corners.mean(axis=0)
    normals[np.sum(normals * middles, axis=1) < 0] *= -1
    # The profiles of the four sides, one per pixel (the sides' points one
    # after the other, ``nums`` per side), read in one go.
    nums = np.maximum((lengths * (1 - 2 * p.edge_trim)).astype(int), 2)
    t = np.concatenate(
        [np.linspace(p.edge_trim, 1 - p.edge_trim, num) for num in nums]
    )
    points = np.repeat(corners, nums, axis=0)
    points += t[:, None] * np.repeat(sides, nums, axis=0)
    point_normals = np.repeat(normals, nums, axis=0)
    s0, ok = edge_offsets(
        rgbf=rgbf,
        points=points - roi_origin,
        normals=point_normals,
        half=p.profile_half_px,
        step=p.profile_step_px,
        inside_hue=p.top_hue,
        outside_hues=(p.top_hue, p.patch_hue),
        params=p,
        min_contrast=p.min_contrast,
    )
    ok = _erode_sides(ok=ok, nums=nums, k=p.edge_erode_samples)
    edge_points = points + s0[:, None] * point_normals
    lines = []
    starts = np.concatenate(([0], np.cumsum(nums)))
    for i in range(NUM_CORNERS):
        side = slice(starts[i], starts[i + 1])
        edge = edge_points[side][ok[side]]
        if len(edge) < 2:
            support[i] = 0.0
            lines.append(None)
            continue
        point, d, rms[i], used = fit_line(
            points=edge, max_residual=p.max_residual_px
        )
        support[i] = used / max(lengths[i], 1e-9)
        lines.append((point, d))
    return lines, support, rms


def refined_corners(
    *,
    rgb: np.ndarray,
    box: tuple[int, int, int, int],
    top_area: float,
    corners: np.ndarray,
    params: BoxDetectionParams,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps 5-6 from the first quad ``corners``, ``refine_iterations``
    times: (corners, support, rms) of the last pass (see
    :func:`fit_edges`). ``box`` is the top region's bounding box (x0, y0,
    x1, y1), ``top_area`` its area (px, for the diagnostics).

    Raises:
        Rejected: an edge is not seen, or two lines are parallel.
    """
    p = params
    height, width = rgb.shape[:2]
    x0, y0, x1, y1 = box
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
        lines, support, rms = fit_edges(
            rgbf=rgbf, roi_origin=roi_origin, corners=corners, params=p
        )
        if any(line is None for line in lines):
            raise Rejected(
                "an edge of the top is not seen",
                top_area_px=top_area,
                edge_support=support,
            )
        # Corner i where line i - 1 meets line i.
        points = np.array([point for point, _ in lines])
        directions = np.array([direction for _, direction in lines])
        corners = intersect_lines(
            p1=_prev(points), d1=_prev(directions), p2=points, d2=directions
        )
        if not np.all(np.isfinite(corners)):
            raise Rejected(
                "parallel edges", top_area_px=top_area, edge_support=support
            )
    return corners, support, rms
