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


def _next(a: np.ndarray) -> np.ndarray:
    """``np.roll(a, -1, axis=0)`` (the same values, without its overhead):
    the next vertex of each vertex."""
    return np.concatenate((a[1:], a[:1]))


def _prev(a: np.ndarray) -> np.ndarray:
    """``np.roll(a, 1, axis=0)``: the previous vertex of each vertex."""
    return np.concatenate((a[-1:], a[:-1]))


def intersect_lines(*, p1, d1, p2, d2) -> np.ndarray:
    """The intersection of the lines p1 + t d1 and p2 + s d2 (NaN if
    parallel)."""
    A = np.array([[d1[0], -d2[0]], [d1[1], -d2[1]]], float)
    # The determinant only tells parallel lines; its 2x2 formula differs
    # from LAPACK's LU product by round-off, far from the threshold.
    if abs(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) < 1e-12:
        return np.full(2, np.nan)
    t, _ = np.linalg.solve(A, np.asarray(p2, float) - np.asarray(p1, float))
    return np.asarray(p1, float) + t * np.asarray(d1, float)


def signed_area(*, polygon: np.ndarray) -> float:
    """The shoelace area of a polygon (N, 2) in (u, v) pixel coordinates.

    Negative when the vertices run counter-clockwise on the screen (v
    points down).
    """
    u, v = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(u * _next(v) - _next(u) * v))


def is_convex(*, corners: np.ndarray) -> bool:
    e = _next(corners) - corners
    f = _next(e)
    cross = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
    return bool(np.all(cross > 0) or np.all(cross < 0))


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


def _quad_from_sides(
    poly: np.ndarray, sides, meets: dict | None = None
) -> np.ndarray | None:
    """Corners from the lines of four sides of ``poly`` (cyclic order).
    ``meets`` caches the intersection of each pair of sides (the
    combinations of :func:`_select_quad` share most of them)."""
    meets = {} if meets is None else meets
    corners = []
    for i in range(NUM_CORNERS):
        a, b = int(sides[i - 1]), int(sides[i])
        corner = meets.get((a, b))
        if corner is None:
            na, nb = (a + 1) % len(poly), (b + 1) % len(poly)
            corner = intersect_lines(
                p1=poly[a],
                d1=poly[na] - poly[a],
                p2=poly[b],
                d2=poly[nb] - poly[b],
            )
            meets[a, b] = corner
        corners.append(corner)
    corners = np.array(corners)
    if not np.all(np.isfinite(corners)) or not is_convex(corners=corners):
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
    e = _next(corners) - corners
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
    None (see :func:`initial_quad`)."""
    p = params
    support = _side_support(poly=poly, contour=contour, tol=p.side_tol_px)
    candidates = np.argsort(support)[::-1][: p.max_candidate_sides]
    best = None
    meets = {}
    for sides in itertools.combinations(sorted(candidates), NUM_CORNERS):
        corners = _quad_from_sides(poly, sides, meets)
        if corners is None or not _contains(corners, hull, contain_tol):
            continue
        parallel = _max_opposite_angle_deg(corners) <= p.max_opposite_angle_deg
        key = (parallel, -abs(signed_area(polygon=corners)))
        if best is None or key > best[0]:
            best = (key, corners)
    return None if best is None else (best[1], best[0][0])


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
    (inside,) = _classify(colours=c_in, hues=(inside_hue,), params=params)
    ok &= inside
    for outside in _classify(colours=c_out, hues=outside_hues, params=params):
        ok &= ~outside
    return s0, ok


def erode_runs(*, ok: np.ndarray, k: int) -> np.ndarray:
    """Drops the k samples at both ends of every run of accepted profiles
    (near an occluder's boundary the profile mixes three colours)."""
    if k <= 0 or len(ok) == 0:
        return ok
    kernel = np.ones((1, 2 * k + 1), np.uint8)
    row = ok.astype(np.uint8)[None, :]
    return cv2.erode(row, kernel, borderType=cv2.BORDER_REPLICATE)[0] > 0


def fit_line(*, points: np.ndarray, max_residual: float):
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
        ok = erode_runs(
            ok=ok_all[start : start + len(pts)], k=p.edge_erode_samples
        )
        start += len(pts)
        edge = pts[ok] + s0[ok, None] * normal
        if len(edge) < 2:
            support[i] = 0.0
            lines.append(None)
            continue
        point, d, rms[i], used = fit_line(
            points=edge, max_residual=p.max_residual_px
        )
        support[i] = used / max(length, 1e-9)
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
        new = []
        for i in range(NUM_CORNERS):
            (pa, da), (pb, db) = lines[i - 1], lines[i]
            new.append(intersect_lines(p1=pa, d1=da, p2=pb, d2=db))
        corners = np.array(new)
        if not np.all(np.isfinite(corners)):
            raise Rejected(
                "parallel edges", top_area_px=top_area, edge_support=support
            )
    return corners, support, rms
