"""The controller's nominal stereo-rig model (P2 sec. II-B).

P2 assumes the stereo rig itself is roughly known ("the stereo-rig is assumed
to be known", P2 sec. II-E): the two intrinsic matrices and the pose of the
right camera relative to the left one. Everything is expressed in the left
camera frame Cl, which uses the OpenCV / Drake camera convention (+z along
the optical axis, +x to the right in the image, +y down).

Frames and notation (monogram):

- ``Cl``, ``Cr``: left and right camera frames.
- ``X_ClCr = (R_ClCr, p_ClCr)``: the pose of the right camera in the left
  camera frame. For a side-by-side rig ``p_ClCr = [b, 0, 0]`` (baseline b
  along the left camera's +x).
- P2 writes ``P_Cr = K_r [R_r^l t_r^l]``. For that matrix to project a point
  expressed in Cl, ``[R_r^l t_r^l]`` must be the *inverse* pose
  ``X_CrCl = (R_CrCl, p_CrCl)`` (it maps Cl coordinates into Cr
  coordinates). This module stores the physically intuitive ``X_ClCr`` and
  builds P_Cr from ``X_CrCl = X_ClCr^-1``, so there is no ambiguity about
  which direction the paper's (R, t) goes.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def intrinsics_matrix(*, focal_x, focal_y, center_x, center_y):
    """Returns the 3x3 pinhole intrinsic matrix K (zero skew)."""
    return np.array(
        [
            [focal_x, 0.0, center_x],
            [0.0, focal_y, center_y],
            [0.0, 0.0, 1.0],
        ]
    )


@dataclasses.dataclass(frozen=True, eq=False)
class StereoRig:
    """A (nominal or true) stereo-rig model, P2 sec. II-B.

    Attributes:
        K_l: 3x3 intrinsics of the left camera.
        K_r: 3x3 intrinsics of the right camera.
        R_ClCr: orientation of the right camera frame in the left camera
            frame.
        p_ClCr: position [m] of the right camera's optical centre in the left
            camera frame (baseline along the left camera's +x for a
            side-by-side rig).
    """

    K_l: np.ndarray
    K_r: np.ndarray
    R_ClCr: np.ndarray
    p_ClCr: np.ndarray

    def __post_init__(self):
        for name, shape in (
            ("K_l", (3, 3)),
            ("K_r", (3, 3)),
            ("R_ClCr", (3, 3)),
            ("p_ClCr", (3,)),
        ):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ValueError(
                    f"StereoRig.{name} must have shape {shape}, "
                    f"got {value.shape}"
                )
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        R = self.R_ClCr
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or (
            np.linalg.det(R) < 0.0
        ):
            raise ValueError("StereoRig.R_ClCr must be a rotation matrix")

    @staticmethod
    def side_by_side(*, K_l, K_r, baseline):
        """A rig with parallel optical axes, right camera at +baseline x."""
        return StereoRig(
            K_l=K_l,
            K_r=K_r,
            R_ClCr=np.eye(3),
            p_ClCr=np.array([baseline, 0.0, 0.0]),
        )

    @property
    def baseline(self):
        """Distance [m] between the two optical centres."""
        return float(np.linalg.norm(self.p_ClCr))

    @property
    def R_CrCl(self):
        """Orientation of the left camera frame in the right camera frame."""
        return self.R_ClCr.T

    @property
    def p_CrCl(self):
        """Position of the left optical centre in the right camera frame."""
        return -self.R_ClCr.T @ self.p_ClCr

    def projection_matrices(self):
        """Returns (P_Cl, P_Cr), the 3x4 projection matrices of P2 sec. II-B.

        P_Cl = K_l [I 0] and P_Cr = K_r [R_CrCl p_CrCl]; both act on
        homogeneous points expressed in the left camera frame Cl.
        """
        P_Cl = self.K_l @ np.hstack([np.eye(3), np.zeros((3, 1))])
        P_Cr = self.K_r @ np.hstack([self.R_CrCl, self.p_CrCl[:, None]])
        return P_Cl, P_Cr


def project_points(*, rig, p_ClQ):
    """Projects points Q (given in Cl) into both cameras.

    Args:
        rig: a StereoRig.
        p_ClQ: (3,) or (N, 3) points in the left camera frame [m].

    Returns:
        (uv_l, uv_r): pixel coordinates, each (2,) or (N, 2). Points behind a
        camera give meaningless (but finite unless the depth is zero) pixels;
        callers check the depth themselves.
    """
    p = np.asarray(p_ClQ, dtype=float)
    single = p.ndim == 1
    p = np.atleast_2d(p)
    homogeneous = np.hstack([p, np.ones((p.shape[0], 1))])
    results = []
    for P in rig.projection_matrices():
        x = homogeneous @ P.T
        results.append(x[:, :2] / x[:, 2:3])
    if single:
        return results[0][0], results[1][0]
    return results[0], results[1]


def perturb_rig(*, rig, error, rng, principal_point_error=None):
    """Returns a deliberately imperfect nominal model of ``rig``.

    Each focal length, each principal-point coordinate (of both cameras) and
    the baseline length are multiplied by an independent factor 1 + u, with
    u uniform in [-error, error]. The relative orientation R_ClCr and the
    baseline direction are kept (docs/architecture.md: the controller has
    a nominal stereo rig, off by a configurable error).

    Beware: a relative error of the principal point is a large error in
    pixels (1 % of cx = 320 px is 3.2 px, independently in each camera),
    and it enters the disparity directly, so it dominates the depth error
    of the triangulation (for a 0.15 m baseline at 1.4 m, 1 % gives a few
    centimetres). ``principal_point_error`` sets its bound separately
    (default: ``error``).

    Args:
        rig: the true StereoRig.
        error: relative error bound, e.g. 0.05 for +-5 %. Must be in [0, 1).
        rng: a numpy ``np.random.Generator``.
        principal_point_error: relative bound for cx, cy (None: ``error``).
    """
    if principal_point_error is None:
        principal_point_error = error
    for name, value in (
        ("error", error),
        ("principal_point_error", principal_point_error),
    ):
        if not 0.0 <= value < 1.0:
            raise ValueError(
                f"perturb_rig: {name} must be in [0, 1), got {value}"
            )

    def factor(bound):
        return 1.0 + rng.uniform(-bound, bound)

    def perturb_K(K):
        return intrinsics_matrix(
            focal_x=K[0, 0] * factor(error),
            focal_y=K[1, 1] * factor(error),
            center_x=K[0, 2] * factor(principal_point_error),
            center_y=K[1, 2] * factor(principal_point_error),
        )

    return StereoRig(
        K_l=perturb_K(rig.K_l),
        K_r=perturb_K(rig.K_r),
        R_ClCr=rig.R_ClCr,
        p_ClCr=rig.p_ClCr * factor(error),
    )
