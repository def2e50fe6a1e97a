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


def bounding_radius(part: _Part) -> float:
    """The radius of a sphere about the part's centre that holds it."""
    if part.kind == "sphere":
        return part.sizes[0]
    if part.kind == "box":
        return 0.5 * float(np.linalg.norm(part.sizes))
    r, length = part.sizes
    return float(np.hypot(r, 0.5 * length))


def segments_near_spheres(
    *, p0: np.ndarray, p1: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """(N, G) bool: segment n (p0 (N, 3) -> p1 (3,)) comes within
    ``radii[g]`` of ``centres[g]`` (G, 3): the broad phase of
    :class:`SceneOccluders`."""
    v = p0 - p1  # (N, 3), from the common end p1.
    w = centres - p1  # (G, 3)
    vv = np.einsum("ij,ij->i", v, v)[:, None]
    wv = v @ w.T  # (N, G)
    s = np.clip(wv / np.maximum(vv, 1e-300), 0.0, 1.0)
    d2 = np.einsum("ij,ij->i", w, w)[None, :] - 2.0 * s * wv + s * s * vv
    return d2 < (radii**2)[None, :]


class SceneOccluders:
    """Every geometry the cameras render (perception role), as primitives.

    :meth:`hidden` tells, for segments from feature points to a common end
    (the camera centre), which are blocked by some geometry other than the
    ones each point lies on. A broad phase (each primitive's bounding
    sphere against all segments, one NumPy expression) leaves the few
    pairs that may meet; each kind of primitive then tests its pairs
    exactly. Raises ``ValueError`` at construction for a rendered geometry
    that is not a primitive (a mesh), naming it.
    """

    def __init__(self, *, inspector: SceneGraphInspector):
        self.geometry_ids = list(inspector.GetAllGeometryIds(Role.kPerception))
        self._index = {g: i for i, g in enumerate(self.geometry_ids)}
        parts = []
        for column, geometry_id in enumerate(self.geometry_ids):
            shape = inspector.GetShape(geometry_id)
            shape_parts = primitive_parts(shape)
            if shape_parts is None:
                name = inspector.GetName(geometry_id)
                raise ValueError(
                    f"projected features: the rendered geometry {name!r} is "
                    f"a {type(shape).__name__}, not a primitive (sphere, "
                    "box, cylinder, capsule)"
                )
            parts += [(column, part) for part in shape_parts]
        self._column = np.array([c for c, _ in parts])
        self._p_GP = np.array([p.p_GP for _, p in parts], float)
        self._radius = np.array([bounding_radius(p) for _, p in parts])
        self._kind = np.array([p.kind for _, p in parts])
        sizes = np.zeros((len(parts), 3))
        for i, (_, part) in enumerate(parts):
            sizes[i, : len(part.sizes)] = part.sizes
        self._sizes = sizes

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
        R = np.array([X.rotation().matrix() for X in poses])[self._column]
        t = np.array([X.translation() for X in poses])[self._column]
        t = t + np.einsum("gij,gj->gi", R, self._p_GP)
        p0 = np.asarray(points_W, float)
        p1 = np.asarray(camera_W, float)
        near = segments_near_spheres(
            p0=p0, p1=p1, centres=t, radii=self._radius
        )
        near &= ~exclude[:, self._column]
        n, g = np.nonzero(near)
        hidden = np.zeros(len(p0), bool)
        for kind in np.unique(self._kind[g]):
            pick = self._kind[g] == kind
            ni, gi = n[pick], g[pick]
            # Into each part's frame: (p - t)^T R.
            a = np.einsum("kj,kji->ki", p0[ni] - t[gi], R[gi])
            b = np.einsum("kj,kji->ki", p1 - t[gi], R[gi])
            hits = _HITS[kind](a, b, self._sizes[gi])
            hidden[ni[hits]] = True
        return hidden
