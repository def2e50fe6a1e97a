"""A pinhole camera over the table plane, for the kinematic simulation.

Ground truth only: the controller never sees this model, only the pixels it
produces.

Conventions. ``X_WC`` is the pose of the camera frame ``C`` in the world
``W`` (table top at ``z = 0``, ``+z`` up). ``C`` is Drake's camera frame
(``RgbdSensor``): ``+z_C`` along the optical axis, ``+x_C`` to the right of
the image and ``+y_C`` down, so pixel ``u`` grows with ``x_C`` and ``v`` with
``y_C``. Orientations given as roll-pitch-yaw use Drake's
``RollPitchYaw`` (``R_WC = Rz(yaw) Ry(pitch) Rx(roll)``); the nadir camera
(looking straight down, image ``u`` along world ``+X``) is ``rpy = (180, 0,
0)`` deg. ``look_at_rotation`` builds ``R_WC`` from a target point instead,
keeping ``x_C`` horizontal.

Intrinsics. Either the focal length in pixels, or the focal length in mm
with the pixel pitch in mm (``f_px = f_mm / pixel_mm``); square pixels, no
skew, principal point at the image centre ``((w - 1)/2, (h - 1)/2)``, no
distortion (P1 assumes a pinhole camera).
"""

import dataclasses
import math

import numpy as np
from pydrake.math import RollPitchYaw


def focal_length_px(*, focal_mm=None, pixel_size_mm=None, focal_px=None):
    """``f_px``: ``focal_px`` if given (> 0), else ``f_mm / pixel_mm``."""
    if focal_px is not None and focal_px > 0.0:
        return float(focal_px)
    if focal_mm is None or pixel_size_mm is None:
        raise ValueError("give focal_px, or focal_mm and pixel_size_mm")
    return float(focal_mm) / float(pixel_size_mm)


def rotation_from_rpy_deg(*, rpy_deg):
    """``R_WC`` from Drake roll-pitch-yaw angles in degrees."""
    rpy = RollPitchYaw(np.radians(np.asarray(rpy_deg, dtype=float)))
    return rpy.ToRotationMatrix().matrix()


def look_at_rotation(*, p_WC, p_WT, roll_deg=0.0):
    """``R_WC`` of a camera at ``p_WC`` whose optical axis hits ``p_WT``.

    ``x_C`` is horizontal (perpendicular to world ``z``) before a rotation
    of ``roll_deg`` about the optical axis; for a camera looking straight
    down, ``x_C`` is world ``+X``.
    """
    z = np.asarray(p_WT, dtype=float) - np.asarray(p_WC, dtype=float)
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0]) if z[2] < 0 else np.array([-1.0, 0, 0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.column_stack([x, y, z])
    c, s = math.cos(math.radians(roll_deg)), math.sin(math.radians(roll_deg))
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return R @ Rz


@dataclasses.dataclass
class PinholeCamera:
    """A calibrated pinhole camera (simulation ground truth)."""

    R_WC: np.ndarray
    p_WC: np.ndarray
    focal_px: float
    width: int = 640
    height: int = 480

    @property
    def K(self):
        cx = 0.5 * (self.width - 1)
        cy = 0.5 * (self.height - 1)
        f = self.focal_px
        return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])

    def project(self, *, p_W):
        """Pixels ``(n, 2)`` and depths ``(n,)`` of world points ``(n, 3)``."""
        p_W = np.atleast_2d(np.asarray(p_W, dtype=float))
        p_C = (p_W - self.p_WC) @ self.R_WC
        uvw = p_C @ self.K.T
        return uvw[:, :2] / uvw[:, 2:3], p_C[:, 2]

    def plane_homography(self):
        """``H_IW``: world plane points ``(X, Y)`` (z = 0) -> pixels."""
        R_CW = self.R_WC.T
        t = -R_CW @ self.p_WC
        M = np.column_stack([R_CW[:, 0], R_CW[:, 1], t])
        H = self.K @ M
        return H / H[2, 2]

    def in_view(self, *, uv, margin=0.0):
        """True for pixels inside the image (with ``margin`` px)."""
        uv = np.atleast_2d(uv)
        return (
            (uv[:, 0] >= margin)
            & (uv[:, 0] <= self.width - 1 - margin)
            & (uv[:, 1] >= margin)
            & (uv[:, 1] <= self.height - 1 - margin)
        )
