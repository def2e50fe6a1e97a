"""The 3-D visual Cartesian space of P2 sec. II-C and II-D, eq. (2)-(14).

A point Q triangulated in the left camera frame (p_ClQ, P2's X_Cl) is
re-oriented into a user-defined frame V with the same origin (eq. 2),
p_VQ = R_VCl p_ClQ, and then projected into two user-defined, orthogonal
virtual pinhole cameras (eq. 3 and 5). Three of the four virtual image
coordinates form the visual position X_s = [x_v1, x_v2, y_v2] in pixels
(eq. 8), whose Jacobian is square and, for a proper choice of the virtual
cameras, full rank (eq. 9-13, Remark 1).

Virtual camera geometry (read off eq. 3 and 5), in frame V:

- camera 1 has its optical centre at c_1 = (o11, lam, o12) and looks along
  -y_V: depth d_1 = lam - y_V, image x = (x_V - o11) / d_1.
- camera 2 has its optical centre at c_2 = (-lam, o21, o22) and looks along
  +x_V: depth d_2 = x_V + lam, image (y_V - o21, z_V - o22) / d_2.

Remark 1 (singularities), derived here from eq. (10). Expanding along the
third column,

    det(J_v) = N / (d_1^2 d_2^3),
    N = d_1 d_2 + (x_V - o11)(y_V - o21)
      = (lam - o21) x_V - (lam + o11) y_V + lam^2 + o11 o21,

(the x_V y_V terms cancel, so N is affine in x_V, y_V and independent of
z_V). Writing c_1, c_2 for the optical centres projected on the x_V-y_V
plane, N = -(c_1 - c_2) x (p - c_1) = |c_1 - c_2| times the signed distance
of (x_V, y_V) from the line through c_1 and c_2. So J_v is singular exactly
on the vertical plane through both virtual optical centres (the virtual
baseline plane, where the two viewing rays are coplanar with the baseline
and depth along camera 2's ray is invisible to x_v1), and it is unbounded on
the two focal planes y_V = lam (d_1 = 0) and x_V = -lam (d_2 = 0), where the
projections themselves are undefined. Compared with the printed Remark 1:

1) "o11 + lam = 0 and o21 - lam = 0" follows from eq. (10): then all three
   coefficients of N vanish (lam^2 + o11 o21 = 0 too), the two optical
   centres coincide and det(J_v) = 0 everywhere.
2) "x_V = -lam and y_V = o21" is the optical centre c_2: N = 0 there, but it
   lies on the focal plane d_2 = 0 where J_v is not defined.
3) "x_V = o11 and y_V = -lam" does not follow from eq. (10): at x_V = o11,
   N = (lam + o11)(lam - y_V), which vanishes at y_V = +lam (the optical
   centre c_1, again on a focal plane), not at y_V = -lam; the printed sign
   appears to be a typo.
The printed list omits the general case: every point of the baseline plane
N = 0 is singular, not only the two optical centres. The printed sufficient
rule "o11 = o21 > lam > max(x_Vmax, y_Vmax)" is right for y_V < lam and
x_V < o (then both terms of N = (lam + o)(lam - y_V) + (o - x_V)(o - lam)
are positive), but it also needs x_V > -lam (camera 2's depth), which
"lam > x_Vmax" does not give unless the bound is read as a bound on |x_V|;
``choose_virtual_cameras`` uses lam > max(|x_V|, |y_V|).

``check_virtual_cameras`` refuses parameters for which the focal planes or
the baseline plane meet a box-shaped workspace (exact: N, d_1 and d_2 are
affine, so their extreme values over the box are at its corners), or for
which J_v is ill-conditioned somewhere on a grid over the box.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools

import numpy as np


@dataclasses.dataclass(frozen=True, eq=False)
class VirtualCameras:
    """The two user-defined virtual cameras of P2 eq. (3)-(5).

    Attributes:
        R_VCl: orientation of the left camera frame in frame V (eq. 2);
            V shares the left camera's origin.
        f_beta: virtual focal length times pixel density f*beta [px]
            (eq. 4), the same for both cameras (P2 footnote 4).
        lam: lambda [m], distance of each virtual camera from O_V along its
            optical axis (eq. 3, 5).
        o11, o12: optical centre of camera 1 in V along x_V and z_V [m].
        o21, o22: optical centre of camera 2 in V along y_V and z_V [m].
        cx, cy: principal point of both virtual images [px].
        theta: roll of the virtual cameras about their optical axes [rad].
            P2 uses theta = 0 (footnote 5); the Jacobian of eq. (9)-(10)
            holds only for theta = 0 (footnote 7), so the Jacobian functions
            refuse other values.
    """

    R_VCl: np.ndarray
    f_beta: float
    lam: float
    o11: float
    o12: float
    o21: float
    o22: float
    cx: float = 0.0
    cy: float = 0.0
    theta: float = 0.0

    def __post_init__(self):
        R = np.array(self.R_VCl, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
            raise ValueError("VirtualCameras.R_VCl must be a 3x3 rotation")
        if np.linalg.det(R) < 0.0:
            raise ValueError("VirtualCameras.R_VCl must be a proper rotation")
        R.setflags(write=False)
        object.__setattr__(self, "R_VCl", R)
        for name in ("f_beta", "lam", "o11", "o12", "o21", "o22", "cx", "cy"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "theta", float(self.theta))
        if self.f_beta <= 0.0:
            raise ValueError("VirtualCameras.f_beta must be positive")
        if self.lam <= 0.0:
            raise ValueError("VirtualCameras.lam must be positive")

    @property
    def p_VC1(self):
        """Optical centre of virtual camera 1 in V [m]."""
        return np.array([self.o11, self.lam, self.o12])

    @property
    def p_VC2(self):
        """Optical centre of virtual camera 2 in V [m]."""
        return np.array([-self.lam, self.o21, self.o22])

    @property
    def R_alpha(self):
        """R_alpha of P2 eq. (8): blkdiag(gamma_1, alpha R(theta)) [px]."""
        c, s = np.cos(self.theta), np.sin(self.theta)
        gamma_1 = self.f_beta / c  # eq. (7)
        return np.array(
            [
                [gamma_1, 0.0, 0.0],
                [0.0, self.f_beta * c, -self.f_beta * s],
                [0.0, self.f_beta * s, self.f_beta * c],
            ]
        )


def _require_theta_zero(cameras):
    if cameras.theta != 0.0:
        raise ValueError(
            "virtual camera roll theta must be 0 for the visual Jacobian "
            "(P2 eq. 9 drops d(rho)/dt, valid only for theta = 0, footnote 7)"
        )


def _rotate_2d(theta, a, b):
    c, s = np.cos(theta), np.sin(theta)
    return c * a - s * b, s * a + c * b


def to_visual_frame(*, cameras, p_ClQ):
    """P2 eq. (2): p_VQ = R_VCl p_ClQ, for (3,) or (N, 3) points."""
    return np.asarray(p_ClQ, dtype=float) @ cameras.R_VCl.T


def virtual_depths(*, cameras, p_VQ):
    """Depths (d_1, d_2) = (lam - y_V, x_V + lam) of Q in the two cameras."""
    p = np.asarray(p_VQ, dtype=float)
    return cameras.lam - p[..., 1], p[..., 0] + cameras.lam


def project_virtual_camera_1(*, cameras, p_VQ):
    """P2 eq. (3): p_v1 = alpha R(theta) [x_V - o11, z_V - o12] / d_1 + C."""
    p = np.asarray(p_VQ, dtype=float)
    d_1, _ = virtual_depths(cameras=cameras, p_VQ=p)
    a, b = _rotate_2d(
        cameras.theta, p[..., 0] - cameras.o11, p[..., 2] - cameras.o12
    )
    k = cameras.f_beta / d_1
    return np.stack([k * a + cameras.cx, k * b + cameras.cy], axis=-1)


def project_virtual_camera_2(*, cameras, p_VQ):
    """P2 eq. (5): p_v2 = alpha R(theta) [y_V - o21, z_V - o22] / d_2 + C."""
    p = np.asarray(p_VQ, dtype=float)
    _, d_2 = virtual_depths(cameras=cameras, p_VQ=p)
    a, b = _rotate_2d(
        cameras.theta, p[..., 1] - cameras.o21, p[..., 2] - cameras.o22
    )
    k = cameras.f_beta / d_2
    return np.stack([k * a + cameras.cx, k * b + cameras.cy], axis=-1)


def visual_position(*, cameras, p_VQ):
    """P2 eq. (8): X_s = [x_v1, x_v2, y_v2] [px] of a point Q given in V.

    x_v1 comes from eq. (3) (equivalently eq. 6), x_v2 and y_v2 from eq. (5).
    For theta = 0 this is X_s = f_beta [(x_V - o11)/d_1, (y_V - o21)/d_2,
    (z_V - o22)/d_2] + [cx, cx, cy] (P2 footnote 7). Accepts (3,) or (N, 3).
    """
    x_v1 = project_virtual_camera_1(cameras=cameras, p_VQ=p_VQ)[..., 0]
    p_v2 = project_virtual_camera_2(cameras=cameras, p_VQ=p_VQ)
    return np.concatenate([x_v1[..., None], p_v2], axis=-1)


def visual_position_from_p_ClQ(*, cameras, p_ClQ):
    """X_s (eq. 8) of a point given in the left camera frame (via eq. 2)."""
    return visual_position(
        cameras=cameras, p_VQ=to_visual_frame(cameras=cameras, p_ClQ=p_ClQ)
    )


@functools.lru_cache(maxsize=16)
def _cos_sin(theta) -> tuple[float, float]:
    """(cos theta, sin theta) as NumPy computes them, as Python floats
    (once per roll angle, not per point)."""
    return float(np.cos(theta)), float(np.sin(theta))


def visual_position_of_point(*, cameras, p_ClQ) -> np.ndarray:
    """X_s (eq. 8, via eq. 2) of one point (3,) given in the left camera
    frame: ``visual_position_from_p_ClQ``'s operations, in its order (so
    the same to the bit), on the three coordinates as Python floats, for
    the callers at the torque loop's rate."""
    x, y, z = to_visual_frame(cameras=cameras, p_ClQ=p_ClQ).tolist()
    c, s = _cos_sin(cameras.theta)
    # Eq. (3): camera 1 sees (x_V, z_V) at depth d_1 = lam - y_V.
    a1, b1 = x - cameras.o11, z - cameras.o12
    k1 = cameras.f_beta / (cameras.lam - y)
    x_v1 = k1 * (c * a1 - s * b1) + cameras.cx
    # Eq. (5): camera 2 sees (y_V, z_V) at depth d_2 = x_V + lam.
    a2, b2 = y - cameras.o21, z - cameras.o22
    k2 = cameras.f_beta / (x + cameras.lam)
    x_v2 = k2 * (c * a2 - s * b2) + cameras.cx
    y_v2 = k2 * (s * a2 + c * b2) + cameras.cy
    return np.array([x_v1, x_v2, y_v2])


def calc_J_v(*, cameras, p_VQ):
    """P2 eq. (10): J_v = d g / d p_VQ, (3, 3) or (N, 3, 3) [1/m].

    g(p_VQ) = [(x_V - o11)/d_1, (y_V - o21)/d_2, (z_V - o22)/d_2] is the
    bracketed vector of eq. (8).
    """
    p = np.asarray(p_VQ, dtype=float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    d_1, d_2 = virtual_depths(cameras=cameras, p_VQ=p)
    J = np.zeros(p.shape[:-1] + (3, 3))
    J[..., 0, 0] = 1.0 / d_1
    J[..., 0, 1] = (x - cameras.o11) / d_1**2
    J[..., 1, 0] = -(y - cameras.o21) / d_2**2
    J[..., 1, 1] = 1.0 / d_2
    J[..., 2, 0] = -(z - cameras.o22) / d_2**2
    J[..., 2, 2] = 1.0 / d_2
    return J


def singularity_numerator(*, cameras, p_VQ):
    """N with det(J_v) = N / (d_1^2 d_2^3) (module docstring, Remark 1).

    N = (lam - o21) x_V - (lam + o11) y_V + lam^2 + o11 o21 [m^2]; it is
    zero on the vertical plane through both virtual optical centres.
    """
    p = np.asarray(p_VQ, dtype=float)
    lam, o11, o21 = cameras.lam, cameras.o11, cameras.o21
    return (
        (lam - o21) * p[..., 0] - (lam + o11) * p[..., 1] + lam**2 + o11 * o21
    )


def det_J_v(*, cameras, p_VQ):
    """Closed-form det(J_v) = N / (d_1^2 d_2^3) [1/m^3]."""
    d_1, d_2 = virtual_depths(cameras=cameras, p_VQ=p_VQ)
    N = singularity_numerator(cameras=cameras, p_VQ=p_VQ)
    return N / (d_1**2 * d_2**3)


def calc_J_alpha(*, cameras, p_VQ):
    """P2 eq. (9): J_alpha = R_alpha J_v [px/m], maps pdot_VQ to Xdot_s."""
    _require_theta_zero(cameras)
    return cameras.R_alpha @ calc_J_v(cameras=cameras, p_VQ=p_VQ)


def calc_J_img(*, cameras, p_VQ, R_ClW):
    """P2 eq. (12): J_img = J_alpha R_VCl R_ClW [px/m].

    Maps the velocity of Q measured in the world (robot base) frame W,
    v_WQ (P2's Xdot_b), to Xdot_s. R_ClW is the orientation of W in the left
    camera frame (P2's R^b_Cl, p_ClQ = R_ClW p_WQ + p_ClWo, eq. 11),
    typically the online estimate of eq. (15).

    Args:
        cameras: VirtualCameras.
        p_VQ: (3,) or (N, 3), the point where the Jacobian is evaluated.
        R_ClW: 3x3 rotation.
    """
    J_alpha = calc_J_alpha(cameras=cameras, p_VQ=p_VQ)
    return J_alpha @ cameras.R_VCl @ np.asarray(R_ClW, dtype=float)


def calc_J_s(*, J_img, Jv_v_WQ):
    """P2 eq. (13): the visual Jacobian J_s = J_img J(q) [px/rad or px/m].

    Args:
        J_img: 3x3 image Jacobian (eq. 12).
        Jv_v_WQ: 3 x n translational Jacobian of the tool point Q in W with
            respect to the joint velocities (P2's J(q); n = 7 for an iiwa).
    """
    return np.asarray(J_img, dtype=float) @ np.asarray(Jv_v_WQ, dtype=float)


def predict_visual_position(*, X_s_measured, J_s, qdot, dt):
    """First-order prediction of X_s between camera frames (eq. 13).

    X_s(t_k + dt) ~= X_s(t_k) + J_s qdot dt, used by the faster torque loop
    between two 25 Hz measurements.
    """
    X_s = np.asarray(X_s_measured, dtype=float)
    return X_s + (np.asarray(J_s, dtype=float) @ np.asarray(qdot)) * dt


def _box_corners(p_V_min, p_V_max):
    return np.array(
        list(itertools.product(*zip(p_V_min, p_V_max, strict=True)))
    )


def _validate_box(p_V_min, p_V_max):
    p_V_min = np.asarray(p_V_min, dtype=float)
    p_V_max = np.asarray(p_V_max, dtype=float)
    if p_V_min.shape != (3,) or p_V_max.shape != (3,):
        raise ValueError("p_V_min and p_V_max must have shape (3,)")
    if np.any(p_V_min > p_V_max):
        raise ValueError("workspace box needs p_V_min <= p_V_max elementwise")
    return p_V_min, p_V_max


def check_virtual_cameras(
    *, cameras, p_V_min, p_V_max, max_condition=100.0, grid_points=7
):
    """Refuses virtual cameras whose J_v is singular over a workspace box.

    The workspace is the axis-aligned box [p_V_min, p_V_max] in frame V
    (P2 Remark 1's "robot workspace defined wrt O_V"). The checks, each
    raising ValueError with a one-line reason:

    1. theta = 0 (the Jacobian of eq. 9 needs it);
    2. the box lies in front of both virtual cameras, d_1 > 0 and d_2 > 0
       (exact: the depths are affine, checked at the corners);
    3. the singular plane N = 0 (module docstring) does not meet the box
       (exact: N is affine, so N has one strict sign at all corners);
    4. cond(J_v) <= max_condition on a grid_points^3 grid over the box
       (near-singularity, including closeness to the focal planes).

    Returns:
        The largest condition number of J_v found on the grid.
    """
    _require_theta_zero(cameras)
    p_V_min, p_V_max = _validate_box(p_V_min, p_V_max)
    corners = _box_corners(p_V_min, p_V_max)
    d_1, d_2 = virtual_depths(cameras=cameras, p_VQ=corners)
    box = ", ".join(
        f"{axis}_V in [{lo:.3g}, {hi:.3g}]"
        for axis, lo, hi in zip("xyz", p_V_min, p_V_max, strict=True)
    )
    if np.min(d_1) <= 0.0:
        raise ValueError(
            f"virtual cameras rejected: focal plane y_V = lam = "
            f"{cameras.lam:.3g} m of camera 1 is not beyond the workspace "
            f"({box}); J_v is unbounded there (P2 eq. 10): increase lam"
        )
    if np.min(d_2) <= 0.0:
        raise ValueError(
            f"virtual cameras rejected: focal plane x_V = -lam = "
            f"{-cameras.lam:.3g} m of camera 2 is not beyond the workspace "
            f"({box}); J_v is unbounded there (P2 eq. 10): increase lam"
        )
    N = singularity_numerator(cameras=cameras, p_VQ=corners)
    if not (np.all(N > 0.0) or np.all(N < 0.0)):
        raise ValueError(
            "virtual cameras rejected: det(J_v) = 0 inside the workspace "
            f"({box}), on the plane through both virtual optical centres "
            f"(lam - o21) x_V - (lam + o11) y_V + lam^2 + o11 o21 = 0 "
            "(P2 Remark 1); use o11 = o21 > lam > max(|x_V|, |y_V|)"
        )
    axes = [
        np.linspace(lo, hi, grid_points)
        for lo, hi in zip(p_V_min, p_V_max, strict=True)
    ]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    worst = float(np.max(np.linalg.cond(calc_J_v(cameras=cameras, p_VQ=grid))))
    if not worst <= max_condition:
        raise ValueError(
            f"virtual cameras rejected: J_v is near-singular over the "
            f"workspace ({box}), cond(J_v) = {worst:.3g} > {max_condition:.3g}"
            " (P2 Remark 1); move the virtual cameras further out"
        )
    return worst


def choose_virtual_cameras(
    *,
    p_V_min,
    p_V_max,
    f_beta,
    R_VCl=None,
    cx=0.0,
    cy=0.0,
    margin=1.0,
    o_ratio=1.5,
):
    """Virtual cameras for a workspace box in V, following P2 Remark 1.

    Remark 1's rule is o11 = o21 > lam > max(x_V, y_V) over the workspace.
    Here lam = (1 + margin) max(|x_V|, |y_V|) over the box (absolute values:
    camera 2 also needs x_V > -lam, see the module docstring), o11 = o21 =
    o_ratio lam with o_ratio > 1, and o12 = o22 = the middle of the box's
    z_V range, so that the workspace is seen near the middle of both
    virtual images. The result is verified with ``check_virtual_cameras``.

    Args:
        p_V_min, p_V_max: (3,) workspace box in V [m].
        f_beta: virtual focal length [px], e.g. the nominal left focal
            length, so that X_s is in pixel-like units.
        R_VCl: orientation of Cl in V (default identity: V = Cl, so the
            workspace lies at positive z_V in front of the stereo head).
        cx, cy: virtual principal point [px].
        margin: relative clearance of lam beyond the workspace bound (> 0).
        o_ratio: o / lam (> 1).
    """
    p_V_min, p_V_max = _validate_box(p_V_min, p_V_max)
    if margin <= 0.0 or o_ratio <= 1.0:
        raise ValueError("choose_virtual_cameras: need margin > 0, o_ratio > 1")
    bound = float(np.max(np.abs(np.concatenate([p_V_min[:2], p_V_max[:2]]))))
    # A workspace hugging x_V = y_V = 0 still needs a finite lam.
    bound = max(bound, 1e-3)
    lam = (1.0 + margin) * bound
    o = o_ratio * lam
    z_mid = 0.5 * (p_V_min[2] + p_V_max[2])
    cameras = VirtualCameras(
        R_VCl=np.eye(3) if R_VCl is None else R_VCl,
        f_beta=f_beta,
        lam=lam,
        o11=o,
        o12=z_mid,
        o21=o,
        o22=z_mid,
        cx=cx,
        cy=cy,
    )
    check_virtual_cameras(cameras=cameras, p_V_min=p_V_min, p_V_max=p_V_max)
    return cameras
