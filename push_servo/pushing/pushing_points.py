"""Selection of the two pushing points on a convex contour (P1 sec. 5).

The contour ``B(gamma)`` is a closed polygon: vertices ordered
counter-clockwise around the mass centre ``G``, densely sampled for a smooth
shape (``ellipse_contour``, ``superellipse_contour``) or exact for a box
(``box_contour``). ``gamma`` is the angle of ``B - G`` measured
counter-clockwise from the motion direction ``y``, so ``gamma in (0, pi)`` is
on the left of the motion axis and ``gamma = pi`` is straight behind ``G``.

For each chord of the polygon, P1 eq. (58) gives the angle ``beta`` from
``y`` to the chord's inward unit normal ``n``. The pushing region is the set
of boundary points with ``beta_min < beta < beta_max`` (eq. 59), where
``mu = tan(beta_max) = -tan(beta_min)``. We take the connected part of that
region that contains the point straight behind ``G`` (``gamma = pi``), with
extremities ``gamma_min < pi < gamma_max``, and choose (eq. 60-61)

    P_L = B(gamma_min + delta_gamma),   P_R = B(gamma_max - delta_gamma).

Our added requirement (P1 Fig. 4 draws it, eq. 43-44 assume it): ``P_L`` must
stay on the left of the motion axis and ``P_R`` on its right, i.e.
``gamma_L < pi < gamma_R``; otherwise, or if the point behind ``G`` is not
pushable, the result is infeasible and says why.

A box. Inside a flat face the inward normal, hence ``beta``, is constant:
the whole face is in the pushing region when ``|beta| < atan(mu)``, and the
neighbouring faces (normals at 90 deg) are not, for ``mu < 1``. The margin
``delta_gamma`` is an *angle seen from G*, as in P1: on the 0.40 m face of a
0.40 x 0.30 m box pushed along its 0.30 m axis the face spans
``gamma in [pi - 53.1 deg, pi + 53.1 deg]``; ``delta_gamma = 10 deg`` puts
the points ``0.15 tan(43.1 deg) = 0.140 m`` either side of the axis, i.e.
6 cm from the corners. Points are found by intersecting the ray at angle
``gamma`` from ``G`` with the contour, which is exact on a polygon.

Points latched in object-fixed coordinates. The pushing points are chosen
once, on the contour of the box's top face in object coordinates (the frame
of ``polar_state.canonical_corners``, metric if it has the box's nominal
size), so that ``beta`` is a physical angle up to the size error, not an
angle distorted by perspective. ``object_to_image`` maps them into the
current image with the current ``H_IO``; ``image_to_object`` expresses an
image point in object coordinates with ``H_IO^-1``.

Coordinates are right-handed by default; pass ``y_down=True`` for a contour
given in pixels (v down); see ``polar_state``.
"""

import dataclasses
import math

import numpy as np

from push_servo.pushing.polar_state import (
    apply_homography,
    canonical_corners,
    flip_image_y,
    normalize,
    signed_angle,
)

_TWO_PI = 2.0 * math.pi
DEFAULT_DELTA_GAMMA = math.radians(10.0)
"""The default margin of eq. (60)-(61), 10 deg (P1's example)."""


@dataclasses.dataclass
class PushingPoints:
    """Result of ``select_pushing_points``."""

    feasible: bool
    reason: str
    p_left: np.ndarray
    """``P_L`` (NaN if infeasible)."""
    p_right: np.ndarray
    """``P_R`` (NaN if infeasible)."""
    beta_left: float
    beta_right: float
    gamma_left: float
    gamma_right: float
    gamma_min: float
    gamma_max: float
    chord_left: int
    """Index of the contour chord that holds ``P_L`` (-1 if infeasible)."""
    chord_right: int
    face_left: int
    """Face id of ``P_L`` (``face_ids`` given) or its chord index."""
    face_right: int


def _infeasible(reason, gamma_min=math.nan, gamma_max=math.nan):
    nan2 = np.full(2, np.nan)
    return PushingPoints(
        feasible=False,
        reason=reason,
        p_left=nan2,
        p_right=nan2.copy(),
        beta_left=math.nan,
        beta_right=math.nan,
        gamma_left=math.nan,
        gamma_right=math.nan,
        gamma_min=gamma_min,
        gamma_max=gamma_max,
        chord_left=-1,
        chord_right=-1,
        face_left=-1,
        face_right=-1,
    )


def chord_betas(*, points, y):
    """P1 eq. (58) per chord ``points[i] -> points[i+1]`` (CCW contour)."""
    points = np.asarray(points, dtype=float)
    e = np.roll(points, -1, axis=0) - points
    n_in = normalize(v=np.stack([-e[:, 1], e[:, 0]], axis=1))
    return signed_angle(a=np.broadcast_to(y, n_in.shape), b=n_in)


def select_pushing_points(
    *,
    points,
    G,
    y,
    mu,
    delta_gamma=DEFAULT_DELTA_GAMMA,
    face_ids=None,
    y_down=False,
) -> PushingPoints:
    """P1 eq. (58)-(61) on a convex contour; see the module note.

    Args:
        points: ``(n, 2)`` contour vertices, counter-clockwise around ``G``
            (seen from above), the polygon closing from the last to the
            first.
        G: the mass centre, inside the contour.
        y: the motion direction (need not be unit).
        mu: the pusher-object friction coefficient (> 0).
        delta_gamma: the margin of eq. (60)-(61) (rad).
        face_ids: optional ``(n,)`` id of the face of each chord (e.g. for a
            densely sampled box); reported as ``face_left/right``.
        y_down: the inputs are pixels with ``v`` down.
    """
    points = np.asarray(points, dtype=float)
    G = np.asarray(G, dtype=float)
    y = np.asarray(y, dtype=float)
    if y_down:
        points, G, y = (flip_image_y(p=q) for q in (points, G, y))
        result = select_pushing_points(
            points=points,
            G=G,
            y=y,
            mu=mu,
            delta_gamma=delta_gamma,
            face_ids=face_ids,
        )
        result.p_left = flip_image_y(p=result.p_left)
        result.p_right = flip_image_y(p=result.p_right)
        return result
    y = normalize(v=y)
    n = points.shape[0]
    beta_max = math.atan(mu)
    gamma = signed_angle(a=np.broadcast_to(y, points.shape), b=points - G)
    gamma = np.mod(gamma, _TWO_PI)
    span = np.mod(np.roll(gamma, -1) - gamma, _TWO_PI)
    beta = chord_betas(points=points, y=y)
    # The chord hit by the ray straight behind G (gamma = pi).
    offset = np.mod(math.pi - gamma, _TWO_PI)
    hits = np.flatnonzero(offset < span)
    if hits.size == 0:
        return _infeasible("G is not inside the contour")
    i0 = int(hits[0])
    if not abs(beta[i0]) < beta_max:
        return _infeasible(
            "the contour straight behind G is outside the friction cone"
        )
    # Grow the region around chord i0 while eq. (59) holds.
    start = math.pi - offset[i0]  # unwrapped gamma at vertex i0
    lo, gamma_lo = i0, start
    for _ in range(n - 1):
        j = (lo - 1) % n
        if j == i0 or not abs(beta[j]) < beta_max:
            break
        lo, gamma_lo = j, gamma_lo - span[j]
    hi, gamma_hi = i0, start + span[i0]
    for _ in range(n - 1):
        j = (hi + 1) % n
        if j == lo or not abs(beta[j]) < beta_max:
            break
        hi, gamma_hi = j, gamma_hi + span[j]
    gamma_l = gamma_lo + delta_gamma
    gamma_r = gamma_hi - delta_gamma
    if not (gamma_l < math.pi < gamma_r):
        return _infeasible(
            "the margin leaves no point on one side of the motion axis",
            gamma_lo,
            gamma_hi,
        )
    # Chords of the region with their unwrapped start angles.
    chords, starts = [], []
    k, g = lo, gamma_lo
    while True:
        chords.append(k)
        starts.append(g)
        if k == hi:
            break
        g += span[k]
        k = (k + 1) % n
    chords = np.array(chords)
    starts = np.array(starts)

    def point_at(gam):
        idx = int(np.searchsorted(starts, gam, side="right") - 1)
        idx = min(max(idx, 0), len(chords) - 1)
        c = int(chords[idx])
        a, b = points[c], points[(c + 1) % n]
        d = np.array([math.cos(gam), math.sin(gam)])
        d = np.array([y[0] * d[0] - y[1] * d[1], y[1] * d[0] + y[0] * d[1]])
        # Solve G + t d = a + s (b - a).
        M = np.column_stack([d, a - b])
        t, _ = np.linalg.solve(M, a - G)
        return G + t * d, c

    p_left, c_left = point_at(gamma_l)
    p_right, c_right = point_at(gamma_r)
    faces = np.arange(n) if face_ids is None else np.asarray(face_ids)
    return PushingPoints(
        feasible=True,
        reason="",
        p_left=p_left,
        p_right=p_right,
        beta_left=float(beta[c_left]),
        beta_right=float(beta[c_right]),
        gamma_left=gamma_l,
        gamma_right=gamma_r,
        gamma_min=gamma_lo,
        gamma_max=gamma_hi,
        chord_left=c_left,
        chord_right=c_right,
        face_left=int(faces[c_left]),
        face_right=int(faces[c_right]),
    )


def polygon_contour(*, vertices, n_per_edge=1):
    """Samples a CCW polygon: ``n_per_edge`` chords per edge.

    Returns:
        ``(points, face_ids)``: ``(m * n_per_edge, 2)`` points and the edge
        index of the chord that starts at each point.
    """
    vertices = np.asarray(vertices, dtype=float)
    nxt = np.roll(vertices, -1, axis=0)
    s = np.arange(n_per_edge) / n_per_edge
    points = (
        vertices[:, None, :] + s[None, :, None] * (nxt - vertices)[:, None, :]
    )
    faces = np.repeat(np.arange(vertices.shape[0]), n_per_edge)
    return points.reshape(-1, 2), faces


def box_contour(*, size, n_per_edge=1):
    """The top-face rectangle in object coordinates, CCW from corner 0.

    Chord ``k`` runs from corner ``k`` to corner ``k + 1``: face 0 is the
    ``+y`` face, 1 the ``-x`` face, 2 the ``-y`` face, 3 the ``+x`` face.
    """
    return polygon_contour(
        vertices=canonical_corners(size=size), n_per_edge=n_per_edge
    )


def superellipse_contour(*, a, b, exponent=2.0, n=720):
    """``|x/a|^e + |y/b|^e = 1`` sampled CCW (``e = 2``: an ellipse).

    Convex for ``exponent >= 1``; box-like for large exponents.
    """
    t = np.linspace(0.0, _TWO_PI, n, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    q = 2.0 / exponent
    x = a * np.sign(c) * np.abs(c) ** q
    y = b * np.sign(s) * np.abs(s) ** q
    return np.stack([x, y], axis=1)


def ellipse_contour(*, a, b, n=720):
    """An ellipse with semi-axes ``a`` (x) and ``b`` (y), sampled CCW."""
    return superellipse_contour(a=a, b=b, exponent=2.0, n=n)


def polygon_centroid(*, points):
    """Area centroid of a simple polygon (the mass centre, uniform)."""
    p = np.asarray(points, dtype=float)
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = 0.5 * cross.sum()
    return ((p + q) * cross[:, None]).sum(axis=0) / (6.0 * area)


def box_pushing_points(
    *, size, y_obj, mu, delta_gamma=DEFAULT_DELTA_GAMMA, max_lever=None
) -> PushingPoints:
    """Pushing points of a box in object coordinates (``G`` at origin).

    ``max_lever`` (optional, object units) slides each point along its face
    towards the motion axis until its lever arm ``|r_x|`` is at most that
    (``limit_lever``).
    """
    points, faces = box_contour(size=size)
    pts = select_pushing_points(
        points=points,
        G=np.zeros(2),
        y=y_obj,
        mu=mu,
        delta_gamma=delta_gamma,
        face_ids=faces,
    )
    if max_lever is not None and pts.feasible:
        limit_lever(pushing=pts, points=points, y=y_obj, max_lever=max_lever)
    return pts


def limit_lever(*, pushing: PushingPoints, points, y, max_lever) -> None:
    """Moves ``P_L`` and ``P_R`` along their chords so that their lever
    arms about the motion axis through ``G`` (the origin), ``|r_x|`` with
    ``x`` to the right of ``y``, are at most ``max_lever``; in place.

    Why: with two pushers on one face, both keep pushing only while
    ``|omega| <= v / |r_x|`` (P1 eq. 5, 43), so the box's tightest turn has
    radius ``|r_x|``. Eq. (60)-(61) put the points near the face's ends;
    nearer the axis the box turns more sharply, which large heading errors
    close to the goal need.
    """
    points = np.asarray(points, dtype=float)
    y = normalize(v=np.asarray(y, dtype=float))
    x = np.array([y[1], -y[0]])
    n = points.shape[0]
    for name, chord, sign in (
        ("p_left", pushing.chord_left, -1.0),
        ("p_right", pushing.chord_right, 1.0),
    ):
        p = getattr(pushing, name)
        if abs(p @ x) <= max_lever:
            continue
        a, b = points[chord], points[(chord + 1) % n]
        da, db = a @ x, b @ x
        if da == db:
            continue
        s = (sign * max_lever - da) / (db - da)
        if 0.0 <= s <= 1.0:
            setattr(pushing, name, a + s * (b - a))


def image_to_object(*, H_IO, p):
    """Expresses image point(s) in object coordinates (``H_IO^-1``)."""
    return apply_homography(H=np.linalg.inv(H_IO), p=p)


def object_to_image(*, H_IO, p):
    """Maps object-fixed point(s) into the image with ``H_IO``."""
    return apply_homography(H=H_IO, p=p)
