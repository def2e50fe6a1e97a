"""The box's top plane in the left camera frame, from the stereo corners.

The controller lifts image points of the box top into 3-D with its own
nominal stereo rig: the four ordered top corners, seen in both images, are
triangulated (P2 eq. 1) and a plane is fitted to them. A left-image pixel
on the top face (a pushing point) then becomes a 3-D point by intersecting
its viewing ray with that plane. The tool marker rides on the tool shaft at
the height of the box top, so a marker on this plane at the pushing
point's pixel has its fingertip against the side face below it.
"""

import dataclasses as dc

import numpy as np

from push_servo.stereo.rig import StereoRig
from push_servo.stereo.triangulation import triangulate_points


@dc.dataclass(frozen=True)
class Plane:
    """A plane n . p = d in the left camera frame, n a unit normal pointing
    towards the camera (up, away from the table, for a head above it)."""

    n: np.ndarray
    d: float


def fit_top_plane(
    *, rig: StereoRig, corners_left: np.ndarray, corners_right: np.ndarray
) -> tuple[Plane, np.ndarray]:
    """Triangulates the four ordered corners and fits their plane.

    Returns the plane and the corners in the left camera frame (4, 3).
    """
    uv_l = np.asarray(corners_left, float).reshape(4, 2)
    uv_r = np.asarray(corners_right, float).reshape(4, 2)
    p_Cl = triangulate_points(rig=rig, uv_l=uv_l, uv_r=uv_r)
    centre = p_Cl.mean(axis=0)
    _, _, Vt = np.linalg.svd(p_Cl - centre)
    n = Vt[2]
    if n @ centre > 0:  # Make the normal point towards the camera.
        n = -n
    return Plane(n=n, d=float(n @ centre)), p_Cl


def lift_pixel(
    *, rig: StereoRig, plane: Plane, uv: np.ndarray, height: float = 0.0
) -> np.ndarray:
    """The point p_Cl on the plane offset by ``height`` along its normal
    whose left-image projection is ``uv``."""
    ray = np.linalg.solve(rig.K_l, np.array([uv[0], uv[1], 1.0]))
    denominator = plane.n @ ray
    if abs(denominator) < 1e-9:
        raise ValueError("the viewing ray is parallel to the box top")
    return ray * (plane.d + height) / denominator


def push_height(*, box_height: float, marker_above_fingertip: float):
    """The markers' height above the top plane (m) at which the fingertips
    push at the box's mid-height, or 0 when that would take the markers
    below the top face (tall boxes: the fingertips then push above the
    mid-height, as they do with the marker at the top face).

    The tool's marker sits ``marker_above_fingertip`` above the fingertip
    centre. With the marker at the top face, a box lower than twice that
    puts the fingertip near the table: 0.022 m of clearance under a
    0.117 m box, which the arm's tracking error in DOWN took up (wide seed
    1007: the fingertip on the table at 250 N).
    """
    return max(0.0, marker_above_fingertip - 0.5 * box_height)


def point_above(
    *,
    rig: StereoRig,
    plane: Plane,
    uv: np.ndarray,
    height: float,
    up: np.ndarray | None = None,
) -> np.ndarray:
    """The point ``height`` above the plane (along ``up``, default its
    normal; ``park.vertical``) over the plane's point whose left-image
    projection is ``uv``.

    Not ``lift_pixel(height=...)``, which stays on the viewing ray: with a
    camera looking down at a slant, that point lies ``height`` times the
    slant's tangent towards the camera from the one straight above.
    """
    up = plane.n if up is None else np.asarray(up, float)
    return lift_pixel(rig=rig, plane=plane, uv=uv) + height * up


def lift_velocity(
    *,
    rig: StereoRig,
    plane: Plane,
    uv: np.ndarray,
    uv_dot: np.ndarray,
    height: float = 0.0,
    h: float = 1e-3,
) -> np.ndarray:
    """The 3-D velocity on the plane of a pixel moving at ``uv_dot``."""
    uv = np.asarray(uv, float)
    uv_dot = np.asarray(uv_dot, float)
    return (
        lift_pixel(rig=rig, plane=plane, uv=uv + h * uv_dot, height=height)
        - lift_pixel(rig=rig, plane=plane, uv=uv - h * uv_dot, height=height)
    ) / (2 * h)


def zoom_depth_scale(*, k: float) -> np.ndarray:
    """How a zoom of both cameras by ``k`` moves nominal 3-D points.

    The nominal stereo model triangulates with fixed focal lengths: when
    both cameras zoom by ``k`` the disparities grow by ``k``, so every
    reconstructed point keeps its ``x, y`` and has its depth divided by
    ``k``, in the left camera's frame (the principal point stays). The
    returned ``S`` multiplies points elementwise.
    """
    return np.array([1.0, 1.0, 1.0 / k])


def plane_after_zoom(*, plane: Plane, k: float) -> Plane:
    """The plane whose points are ``S p`` (``zoom_depth_scale``) for the
    points ``p`` of ``plane``: ``n . p = d`` with ``p = S^-1 p'``, so the
    normal becomes ``S^-1 n`` (normalised)."""
    n = plane.n / zoom_depth_scale(k=k)
    norm = np.linalg.norm(n)
    return Plane(n=n / norm, d=plane.d / norm)
