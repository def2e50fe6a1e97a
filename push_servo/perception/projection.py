"""The maths of the projected features: pinhole projection, the points
sampled on each feature, the detectors' validity rules and the pixel noise.

Plain functions, testable without a diagram; the system that uses them is
:class:`push_servo.perception.projected_features.ProjectedFeatures`. Each
validity rule mirrors one of the OpenCV detectors' (``box_detection``,
``tool_detection``, ``fiducials``) and returns the detector's own reason
("" when valid), computed from the true geometry instead of the pixels:

- box top: turned towards the camera, every corner in front of the camera,
  inside the image (the detector rejects a region touching the border),
  at most one corner hidden and not the patch's (the detector recovers
  one hidden corner by intersecting its two edges' lines,
  ``box_detection``'s note on occlusion; the edges' support is checked
  below), and the detector's own checks on the visible part: region
  area, a convex quad with plausible corner angles, every edge seen over
  ``min_edge_support`` of its length, the visible share of the face at
  least ``min_area_ratio``, the patch seen (``min_patch_area_px``) and
  clearly at one corner;
- tool marker: in front of the camera, the visible disc inside the image,
  its visible area at least ``min_area_px``, the visible outline spanning
  at least ``min_coverage_deg`` (largest gap removed, as the detector
  measures it) with enough points, and the visible share of the disc at
  least ``min_fill``;
- fiducials: all four discs wholly in view and unhidden, each at least
  ``min_area`` px (a partly hidden disc shifts the detector's centroid;
  here it is simply not seen).
"""

from __future__ import annotations

import functools

import numpy as np
from pydrake.math import RigidTransform

from push_servo.perception.box_detection import (
    BoxDetectionParams,
)
from push_servo.perception.box_outline import corner_angles_deg, is_convex
from push_servo.perception.tool_detection import (
    MarkerDetectionParams,
    angular_coverage_deg,
)

# Where VTK draws a scene point: half a pixel up and left of Drake's
# CameraInfo model (measured by tests/perception/test_perception_box.py,
# test_render_half_pixel_offset). The projected features are the pixels
# the detectors would give on the rendered images, so they include it.
RENDER_OFFSET_PX = np.array([-0.5, -0.5])

# The corners of a box's top face in units of its half sizes, in the
# object-fixed order of box.sdf: 0 = (+x, +y), then counter-clockwise seen
# from above.
CORNER_SIGNS = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)

# The corner the magenta patch marks (CORNER_SIGNS order): the detector
# needs it seen to order the corners.
PATCH_CORNER = 0

# Smallest distance (m) in front of a camera (its clipping_near if larger).
MIN_DEPTH = 1e-6


def polygon_area(polygon: np.ndarray) -> float:
    """The unsigned shoelace area of a polygon (N, 2)."""
    u, v = polygon[:, 0], polygon[:, 1]
    return 0.5 * abs(
        float(u[:-1] @ v[1:] - u[1:] @ v[:-1])
        + float(u[-1] * v[0] - u[0] * v[-1])
    )


def zoomed_K(*, K: np.ndarray, scale: float) -> np.ndarray:
    """``K`` with both focal lengths times ``scale`` about the fixed
    principal point (``zoom_camera.zoomed_intrinsics``)."""
    K = np.array(K, float)
    K[0, 0] *= scale
    K[1, 1] *= scale
    return K


def project_points(
    *, K: np.ndarray, X_WC: RigidTransform, p_W: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) and depths (N,) of world points (N, 3) in a pinhole
    camera ``K [R | t]`` with ``[R | t] = X_WC^-1`` (Drake's camera frame:
    +z the optical axis). Points at or behind the centre get NaN pixels."""
    p_W = np.atleast_2d(np.asarray(p_W, float))
    R = X_WC.rotation().matrix()
    p_C = (p_W - X_WC.translation()) @ R
    depth = p_C[:, 2]
    uvw = p_C @ np.asarray(K, float).T
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = uvw[:, :2] / uvw[:, 2:]
    uv[depth <= 0] = np.nan
    return uv, depth


def face_samples(
    *, size: tuple[float, float], n_edge: int, grid: tuple[int, int], trim
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points of a centred rectangle of ``size`` (x, y) at z = 0: its
    corners (4, 2) in the order of ``CORNER_SIGNS``, ``n_edge`` points
    along each side i (from corner i to i + 1, trimmed by ``trim`` of its
    length at both ends; (4, n_edge, 2)) and a grid of cell centres
    (grid[0] x grid[1], (M, 2))."""
    half = 0.5 * np.asarray(size, float)
    corners = CORNER_SIGNS * half
    s = np.linspace(trim, 1.0 - trim, n_edge)
    edges = np.array(
        [
            corners[i] + s[:, None] * (corners[(i + 1) % 4] - corners[i])
            for i in range(4)
        ]
    )
    gx = (np.arange(grid[0]) + 0.5) / grid[0] * 2.0 - 1.0
    gy = (np.arange(grid[1]) + 0.5) / grid[1] * 2.0 - 1.0
    cells = np.array([[x, y] for x in gx for y in gy]) * half
    return corners, edges, cells


def lift(*, xy: np.ndarray, z: float) -> np.ndarray:
    """(N, 2) points -> (N, 3) at height ``z``."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    return np.c_[xy, np.full(len(xy), z)]


def sphere_view_samples(
    *,
    centre_W: np.ndarray,
    radius: float,
    camera_W: np.ndarray,
    n_rim: int = 24,
    n_rings: int = 3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points of a sphere as a camera at ``camera_W`` sees it.

    Returns (rim (n_rim, 3), the points of the sphere's outline, where the
    viewing rays touch it; interior (n_rings * n_rim / 2, 3), equal-area
    samples of the visible cap, at disc radii sqrt((i + 1/2) / n_rings) of
    the outline; the rim points' angles about the view axis (n_rim,)).
    """
    c = np.asarray(centre_W, float)
    w = c - np.asarray(camera_W, float)
    d = float(np.sqrt(w @ w))
    w /= d
    # A basis (e1, e2) of the plane normal to the view axis w.
    e1 = np.array([w[1], -w[0], 0.0])  # w x z
    if e1 @ e1 < 1e-18:
        e1 = np.array([0.0, w[2], -w[1]])  # w x x
    e1 /= np.sqrt(e1 @ e1)
    e2 = np.array(
        [
            w[1] * e1[2] - w[2] * e1[1],
            w[2] * e1[0] - w[0] * e1[2],
            w[0] * e1[1] - w[1] * e1[0],
        ]
    )
    ratio = min(radius / d, 1.0)
    cos, sin, rho, angles = _view_pattern(n_rim=n_rim, n_rings=n_rings)
    ring = cos[:, None] * e1 + sin[:, None] * e2
    outline = np.sqrt(1 - ratio**2) * radius
    rim = (c - w * radius * ratio) + outline * ring[:n_rim]
    lateral = ring[n_rim:]
    depth = np.sqrt(1.0 - rho**2)[:, None]
    interior = c + radius * (rho[:, None] * lateral - depth * w)
    return rim, interior, angles


@functools.cache
def _view_pattern(*, n_rim: int, n_rings: int):
    """cos, sin of the rim's then the rings' angles, the rings' disc
    radii, the rim's angles (see ``sphere_view_samples``)."""
    angles = np.linspace(0.0, 2.0 * np.pi, n_rim, endpoint=False)
    n_ring = max(n_rim // 2, 4)
    ring_angles, rho = [], []
    for i in range(n_rings):
        a = np.linspace(0.0, 2.0 * np.pi, n_ring, endpoint=False)
        ring_angles.append(a + (np.pi / n_ring) * (i % 2))
        rho.append(np.full(n_ring, np.sqrt((i + 0.5) / n_rings)))
    a = np.concatenate([angles, *ring_angles])
    return np.cos(a), np.sin(a), np.concatenate(rho), angles


def disc_samples(*, radius: float, n_rim: int = 8) -> np.ndarray:
    """A flat disc's centre and ``n_rim`` points of its rim, at z = 0 of
    its frame ((1 + n_rim, 3))."""
    a = np.linspace(0.0, 2.0 * np.pi, n_rim, endpoint=False)
    rim = radius * np.c_[np.cos(a), np.sin(a), np.zeros(n_rim)]
    return np.vstack([np.zeros(3), rim])


def inside_image(
    *, uv: np.ndarray, image_size: tuple[int, int], margin_px: float
) -> np.ndarray:
    """(N,) bool: the pixels (N, 2) lie where the detectors accept them,
    ``margin_px`` from the border (pixel centres at integers: the image
    spans [-0.5, size - 0.5])."""
    uv = np.atleast_2d(uv)
    lo = margin_px - 0.5
    hi = np.asarray(image_size, float) - margin_px - 0.5
    ok = np.all(np.isfinite(uv), axis=1)
    with np.errstate(invalid="ignore"):
        ok &= np.all((uv >= lo) & (uv <= hi), axis=1)
    return ok


def box_top_reason(
    *,
    corners_uv: np.ndarray,
    corners_depth: np.ndarray,
    corners_visible: np.ndarray,
    facing: bool,
    edges_visible: np.ndarray,
    face_visible: float,
    patch_uv: np.ndarray,
    patch_visible: float,
    image_size: tuple[int, int],
    near: float = MIN_DEPTH,
    params: BoxDetectionParams | None = None,
) -> str:
    """Why the box top would not be detected ("" when it would).

    ``corners_uv`` (4, 2) and ``corners_depth`` (4,) are the projected
    corners, ``corners_visible`` (4,) whether each is unhidden,
    ``edges_visible`` (4, n) the same for points along each side,
    ``face_visible`` the unhidden share of the face, ``patch_uv`` (4, 2)
    the patch's projected corners and ``patch_visible`` its unhidden
    share. See the module docstring for the rules.
    """
    p = BoxDetectionParams() if params is None else params
    if not facing:
        return "top face turned away from the camera"
    if np.any(corners_depth <= max(near, MIN_DEPTH)):
        return "a corner is behind the camera"
    if not np.all(
        inside_image(
            uv=corners_uv, image_size=image_size, margin_px=p.border_margin_px
        )
    ):
        return "top region touches the image border"
    hidden = np.flatnonzero(~np.asarray(corners_visible, bool))
    if len(hidden) > 1 or PATCH_CORNER in hidden:
        return "a corner is hidden"
    quad_area = polygon_area(corners_uv)
    if quad_area * face_visible < p.min_top_area_px:
        return "top region too small"
    if not is_convex(corners=corners_uv):
        return "quadrilateral not convex"
    angles = corner_angles_deg(corners=corners_uv)
    if np.any(angles < p.min_corner_angle_deg) or np.any(
        angles > p.max_corner_angle_deg
    ):
        return "implausible corner angles"
    if np.any(np.mean(edges_visible, axis=1) < p.min_edge_support):
        return "an edge of the top has too little support"
    if face_visible < p.min_area_ratio:
        return "top region area does not match the quadrilateral"
    patch_area = polygon_area(patch_uv) * patch_visible
    if patch_area < p.min_patch_area_px:
        return "patch not seen"
    patch_centre = patch_uv.mean(axis=0)
    distance = np.sort(np.linalg.norm(corners_uv - patch_centre, axis=1))
    if distance[0] > p.max_patch_corner_ratio * distance[1]:
        return "patch not clearly at one corner"
    return ""


def marker_reason(
    *,
    centre_uv: np.ndarray,
    centre_depth: float,
    rim_uv: np.ndarray,
    rim_visible: np.ndarray,
    interior_visible: np.ndarray,
    image_size: tuple[int, int],
    near: float = MIN_DEPTH,
    params: MarkerDetectionParams | None = None,
) -> str:
    """Why a tool marker would not be detected ("" when it would).

    ``centre_uv`` is the projected sphere centre, ``rim_uv`` (n, 2) its
    projected outline (``sphere_view_samples``), ``rim_visible`` (n,) and
    ``interior_visible`` (m,) which outline and cap samples are unhidden.
    """
    p = MarkerDetectionParams() if params is None else params
    if centre_depth <= max(near, MIN_DEPTH) or not np.all(np.isfinite(rim_uv)):
        return "marker behind the camera"
    fill = float(np.mean(interior_visible))
    area = polygon_area(rim_uv) * fill
    if fill == 0.0 or not np.any(rim_visible):
        return "no blob of the marker colour"
    if area < p.min_area_px:
        return "marker blob too small"
    seen = inside_image(
        uv=rim_uv[rim_visible],
        image_size=image_size,
        margin_px=p.border_margin_px,
    )
    if not np.all(seen):
        return "marker touches the image border"
    if np.mean(rim_visible) * p.num_rays < p.min_edge_points:
        return "too few outline points"
    d = rim_uv[rim_visible] - centre_uv
    coverage = angular_coverage_deg(np.arctan2(d[:, 1], d[:, 0]))
    if coverage < p.min_coverage_deg:
        return "too little of the outline is seen"
    if fill < p.min_fill:
        return "too little of the marker is seen"
    return ""


def fiducials_reason(
    *,
    uv: np.ndarray,
    depth: np.ndarray,
    visible: np.ndarray,
    image_size: tuple[int, int],
    near: float = MIN_DEPTH,
    min_area: float = 12.0,
) -> str:
    """Why the fiducials would not be measured ("" when they would).

    ``uv`` (k, n, 2), ``depth`` (k, n) and ``visible`` (k, n) are, per
    disc, its centre and rim samples (``disc_samples``) projected and
    whether each is unhidden. All k discs must be wholly seen and inside
    the image, each at least ``min_area`` px.
    """
    if np.any(depth <= max(near, MIN_DEPTH)):
        return "a fiducial is behind the camera"
    if not np.all(visible):
        return "a fiducial is hidden"
    flat = uv.reshape(-1, 2)
    if not np.all(inside_image(uv=flat, image_size=image_size, margin_px=0)):
        return "a fiducial is outside the image"
    for disc in uv:
        if polygon_area(disc[1:]) < min_area:
            return "a fiducial is too small"
    return ""


def frame_noise(
    *, seed: int, stream: int, frame: int, std: float, size: int
) -> np.ndarray:
    """``size`` Gaussian pixel errors (std ``std``) for one camera frame.

    Drawn from a generator seeded by (``seed``, ``stream``, ``frame``):
    the noise of a frame is the same however the simulation got there
    (a fresh context, a rerun, a skipped frame), and streams (cameras)
    are independent.
    """
    if std == 0.0:
        return np.zeros(size)
    rng = np.random.default_rng([int(seed), int(stream), int(frame)])
    return std * rng.standard_normal(size)


def held(*, last: np.ndarray, new: np.ndarray, valid: bool) -> np.ndarray:
    """The feature systems' hold: the new value when valid, else the last
    valid one."""
    return np.asarray(new, float) if valid else np.asarray(last, float)
