"""Stereo triangulation, P2 eq. (1).

Given the pixels p_l = [x1, y1] and p_r = [x2, y2] of a point Q in the left
and right images and the projection matrices P_Cl, P_Cr of the (nominal)
rig, P2 eq. (1) recovers p_ClQ (P2's X_Cl, the point in the left camera
frame) as the null vector of the 4x4 matrix A, A [p_ClQ; 1] = 0 (the linear
triangulation of Hartley & Zisserman, sec. 12.2).

Note on the printed eq. (1): all four rows of A are printed with the
elements p^l_ij of P_Cl, although the text below it defines p^r_ij. Rows 3
and 4 (the right-image rows, with x2 and y2) must use P_Cr. With P_Cl in
all four rows, the rows span those of P_Cl, whose null vector is the left
camera centre: the printed A would "triangulate" every point to p_ClQ = 0.
``triangulation_matrix`` uses P_Cr there.

``triangulate_points`` is the production path (OpenCV's
``cv2.triangulatePoints``, which solves the same homogeneous system by SVD);
``triangulate_points_dlt`` is the documented numpy equivalent, built from
eq. (1) (rows 3-4 from P_Cr) and used in tests to cross-check OpenCV.
"""

from __future__ import annotations

import cv2
import numpy as np

# A homogeneous solution with |w| below this (relative to its norm) is a
# point at infinity (zero disparity); it is returned as NaN.
_MIN_RELATIVE_W = 1e-12


def _as_pixel_array(uv, name):
    uv = np.asarray(uv, dtype=float)
    single = uv.ndim == 1
    uv = np.atleast_2d(uv)
    if uv.shape[1] != 2:
        raise ValueError(f"{name} must have shape (2,) or (N, 2)")
    return uv, single


def _dehomogenize(X_h):
    """(N, 4) homogeneous points -> (N, 3), NaN for points at infinity."""
    w = X_h[:, 3]
    scale = np.linalg.norm(X_h, axis=1)
    at_infinity = np.abs(w) <= _MIN_RELATIVE_W * scale
    w_safe = np.where(at_infinity, 1.0, w)
    p = X_h[:, :3] / w_safe[:, None]
    p[at_infinity] = np.nan
    return p


def triangulation_matrix(*, P_Cl, P_Cr, uv_l, uv_r):
    """The 4x4 matrix A of P2 eq. (1) for one pixel pair.

    Rows: x1 P3^l - P1^l, y1 P3^l - P2^l, x2 P3^r - P1^r, y2 P3^r - P2^r,
    where Pi^c is row i of P_Cc (see the module note on the printed typo).
    """
    x1, y1 = np.asarray(uv_l, dtype=float)
    x2, y2 = np.asarray(uv_r, dtype=float)
    P_Cl = np.asarray(P_Cl, dtype=float)
    P_Cr = np.asarray(P_Cr, dtype=float)
    return np.array(
        [
            x1 * P_Cl[2] - P_Cl[0],
            y1 * P_Cl[2] - P_Cl[1],
            x2 * P_Cr[2] - P_Cr[0],
            y2 * P_Cr[2] - P_Cr[1],
        ]
    )


def triangulate_points_dlt(*, rig, uv_l, uv_r):
    """P2 eq. (1) solved with numpy: the right singular vector of A.

    Args:
        rig: the (nominal) StereoRig used by the controller.
        uv_l: (2,) or (N, 2) left-image pixels [px].
        uv_r: (2,) or (N, 2) right-image pixels [px], same N.

    Returns:
        p_ClQ, (3,) or (N, 3) [m], in the left camera frame; NaN rows for
        points at infinity (zero disparity).
    """
    uv_l, single = _as_pixel_array(uv_l, "uv_l")
    uv_r, _ = _as_pixel_array(uv_r, "uv_r")
    if uv_l.shape != uv_r.shape:
        raise ValueError("uv_l and uv_r must have the same shape")
    P_Cl, P_Cr = rig.projection_matrices()
    X_h = np.empty((uv_l.shape[0], 4))
    for i in range(uv_l.shape[0]):
        A = triangulation_matrix(
            P_Cl=P_Cl, P_Cr=P_Cr, uv_l=uv_l[i], uv_r=uv_r[i]
        )
        _, _, Vt = np.linalg.svd(A)
        X_h[i] = Vt[-1]
    p = _dehomogenize(X_h)
    return p[0] if single else p


def triangulate_points(*, rig, uv_l, uv_r):
    """P2 eq. (1) with OpenCV's ``cv2.triangulatePoints``.

    Same arguments and result as ``triangulate_points_dlt``.
    """
    uv_l, single = _as_pixel_array(uv_l, "uv_l")
    uv_r, _ = _as_pixel_array(uv_r, "uv_r")
    if uv_l.shape != uv_r.shape:
        raise ValueError("uv_l and uv_r must have the same shape")
    P_Cl, P_Cr = rig.projection_matrices()
    X_h = cv2.triangulatePoints(
        P_Cl, P_Cr, np.ascontiguousarray(uv_l.T), np.ascontiguousarray(uv_r.T)
    )
    p = _dehomogenize(np.asarray(X_h, dtype=float).T)
    return p[0] if single else p


def camera_depths(*, rig, p_ClQ):
    """Depths (z) of Q in the left and right camera frames [m].

    Returns (z_l, z_r), scalars or (N,) arrays.
    """
    p = np.asarray(p_ClQ, dtype=float)
    z_l = p[..., 2]
    z_r = (p @ rig.R_CrCl.T + rig.p_CrCl)[..., 2]
    return z_l, z_r


def is_triangulation_valid(*, rig, p_ClQ, min_depth=1e-3):
    """True where p_ClQ is finite and in front of both cameras."""
    p = np.asarray(p_ClQ, dtype=float)
    finite = np.all(np.isfinite(p), axis=-1)
    with np.errstate(invalid="ignore"):
        z_l, z_r = camera_depths(rig=rig, p_ClQ=np.where(np.isfinite(p), p, 0))
    return finite & (z_l > min_depth) & (z_r > min_depth)
