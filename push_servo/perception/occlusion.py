"""Is a point hidden from a camera? Segments against the scene's primitives.

The projected features (:mod:`push_servo.perception.projected_features`)
decide whether a feature point is seen by casting the segment from the
point to the camera centre against every geometry the cameras render
(SceneGraph's perception role). Every such geometry in the scene is a
primitive (the iiwa links are cylinders and a sphere, the tools a
cylinder and two spheres, the box, its pattern, the table and the
occluder panel are boxes, the fiducials cylinders; ``models/``), so the
tests are analytic: each primitive in its own frame, all segments at once
(NumPy).

A segment p(t) = p0 + t (p1 - p0), t in [0, 1], hits a primitive when some
t of it lies strictly inside the primitive's volume. The plain functions
``segments_hit_*`` take the segments in the primitive's frame (and
broadcast over any leading axes);
:class:`SceneOccluders` gathers the primitives from a ``SceneGraph`` and
tests segments in the world with poses from a ``QueryObject``.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import (
    Box,
    Capsule,
    Cylinder,
    QueryObject,
    Role,
    SceneGraphInspector,
    Sphere,
)

# Parallel to a slab's planes below this (in |d_i|, metres over the segment).
_EPS = 1e-12


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _overlaps(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Whether [lo, hi] meets the segment's [0, 1] with positive length."""
    return (np.maximum(lo, 0.0) < np.minimum(hi, 1.0)) & (lo < hi)


def _slab(p0: np.ndarray, d: np.ndarray, half):
    """(lo, hi) of t with |p0 + t d| < half (one axis; broadcast arrays);
    empty intervals have lo > hi."""
    moving = np.abs(d) > _EPS
    safe = np.where(moving, d, 1.0)
    t_a = (-half - p0) / safe
    t_b = (half - p0) / safe
    inside = np.abs(p0) < half
    lo = np.where(moving, np.minimum(t_a, t_b), np.where(inside, -np.inf, 1.0))
    hi = np.where(moving, np.maximum(t_a, t_b), np.where(inside, np.inf, 0.0))
    return lo, hi


def _quadratic(a, b, c):
    """(lo, hi) of t with a t^2 + b t + c < 0 (a >= 0; empty: lo > hi)."""
    degenerate = a <= _EPS
    disc = b * b - 4.0 * a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    safe = np.where(degenerate, 1.0, 2.0 * a)
    lo = np.where(disc > 0, (-b - root) / safe, 1.0)
    hi = np.where(disc > 0, (-b + root) / safe, 0.0)
    # No motion across the round part: inside for all t, or never.
    lo = np.where(degenerate, np.where(c < 0, -np.inf, 1.0), lo)
    hi = np.where(degenerate, np.where(c < 0, np.inf, 0.0), hi)
    return lo, hi


def segments_hit_sphere(*, p0: np.ndarray, p1: np.ndarray, radius):
    """Segments p0 -> p1 (..., 3), in the sphere's frame (centre at the
    origin), that pass inside it: (...) bool. ``radius`` broadcasts
    against the leading axes (as do the other shapes' sizes)."""
    d = p1 - p0
    lo, hi = _quadratic(_dot(d, d), 2.0 * _dot(p0, d), _dot(p0, p0) - radius**2)
    return _overlaps(lo, hi)


def segments_hit_box(*, p0: np.ndarray, p1: np.ndarray, size):
    """Segments in the box's frame (centred, sides ``size`` (..., 3) along
    its axes) that pass inside it."""
    d = p1 - p0
    size = np.asarray(size, float)
    lo, hi = _slab(p0[..., 0], d[..., 0], 0.5 * size[..., 0])
    for i in (1, 2):
        a, b = _slab(p0[..., i], d[..., i], 0.5 * size[..., i])
        lo, hi = np.maximum(lo, a), np.minimum(hi, b)
    return _overlaps(lo, hi)


def segments_hit_cylinder(*, p0: np.ndarray, p1: np.ndarray, radius, length):
    """Segments in the cylinder's frame (axis z, centred) that pass
    inside it."""
    d = p1 - p0
    lo, hi = _slab(p0[..., 2], d[..., 2], 0.5 * length)
    a, b = _quadratic(
        d[..., 0] ** 2 + d[..., 1] ** 2,
        2.0 * (p0[..., 0] * d[..., 0] + p0[..., 1] * d[..., 1]),
        p0[..., 0] ** 2 + p0[..., 1] ** 2 - radius**2,
    )
    return _overlaps(np.maximum(lo, a), np.minimum(hi, b))


# A primitive as the batch test keeps it: its kind, its sizes (sphere:
# radius; box: 3 sides; cylinder: radius, length) and its pose in the
# geometry's frame (a capsule is a cylinder and two spheres).
@dc.dataclass
class _Part:
    kind: str
    sizes: tuple
    p_GP: tuple = (0.0, 0.0, 0.0)


def primitive_parts(shape) -> list[_Part] | None:
    """The parts of a Drake ``Shape`` for the batch test, or None if the
    shape is not a supported primitive (sphere, box, cylinder, capsule)."""
    if isinstance(shape, Sphere):
        return [_Part("sphere", (shape.radius(),))]
    if isinstance(shape, Box):
        return [_Part("box", (shape.width(), shape.depth(), shape.height()))]
    if isinstance(shape, Cylinder):
        return [_Part("cylinder", (shape.radius(), shape.length()))]
    if isinstance(shape, Capsule):
        r, h = shape.radius(), 0.5 * shape.length()
        return [
            _Part("cylinder", (r, shape.length())),
            _Part("sphere", (r,), (0.0, 0.0, -h)),
            _Part("sphere", (r,), (0.0, 0.0, h)),
        ]
    return None


_HITS = {
    "sphere": lambda p0, p1, s: segments_hit_sphere(
        p0=p0, p1=p1, radius=s[:, 0]
    ),
    "box": lambda p0, p1, s: segments_hit_box(p0=p0, p1=p1, size=s),
    "cylinder": lambda p0, p1, s: segments_hit_cylinder(
        p0=p0, p1=p1, radius=s[..., 0], length=s[..., 1]
    ),
}


class SceneOccluders:
    """Every geometry the cameras render (perception role), as primitives.

    :meth:`hidden` tells, for segments from feature points to a camera
    centre, which are blocked by some geometry other than the ones each
    point lies on: one NumPy test per kind of primitive for all segments
    and all primitives of that kind. Raises ``ValueError`` at
    construction for a rendered geometry that is not a primitive (a mesh),
    naming it.
    """

    def __init__(self, *, inspector: SceneGraphInspector):
        self.geometry_ids = list(inspector.GetAllGeometryIds(Role.kPerception))
        self._index = {g: i for i, g in enumerate(self.geometry_ids)}
        groups: dict[str, list] = {}
        for column, geometry_id in enumerate(self.geometry_ids):
            shape = inspector.GetShape(geometry_id)
            parts = primitive_parts(shape)
            if parts is None:
                name = inspector.GetName(geometry_id)
                raise ValueError(
                    f"projected features: the rendered geometry {name!r} is "
                    f"a {type(shape).__name__}, not a primitive (sphere, "
                    "box, cylinder, capsule)"
                )
            for part in parts:
                groups.setdefault(part.kind, []).append((column, part))
        self._groups = [
            (
                kind,
                np.array([c for c, _ in members]),
                np.array([p.sizes for _, p in members], float),
                np.array([p.p_GP for _, p in members], float),
            )
            for kind, members in groups.items()
        ]

    def index(self, geometry_id) -> int:
        """The column of a geometry in the ``exclude`` masks."""
        return self._index[geometry_id]

    def hidden(
        self,
        *,
        query: QueryObject,
        points_W: np.ndarray,
        camera_W: np.ndarray,
        exclude: np.ndarray,
    ) -> np.ndarray:
        """(N,) bool: the segment from each point (N, 3) to ``camera_W``
        (3,) passes inside a geometry that is not excluded for it
        (``exclude`` (N, number of geometries) bool)."""
        poses = [query.GetPoseInWorld(g) for g in self.geometry_ids]
        R_all = np.array([X.rotation().matrix() for X in poses])
        t_all = np.array([X.translation() for X in poses])
        p0 = np.asarray(points_W, float)
        p1 = np.asarray(camera_W, float)
        hidden = np.zeros(len(p0), bool)
        for kind, columns, sizes, p_GP in self._groups:
            R = R_all[columns]  # (G, 3, 3)
            t = t_all[columns] + np.einsum("gij,gj->gi", R, p_GP)
            # Into each part's frame, (p - t)^T R: (G, N, 3) and (G, 1, 3).
            a = np.matmul(p0[None, :, :] - t[:, None, :], R)
            b = np.matmul((p1 - t)[:, None, :], R)
            hits = _HITS[kind](a, b, sizes[:, None, :]) & ~exclude[:, columns].T
            hidden |= hits.any(axis=0)
        return hidden
