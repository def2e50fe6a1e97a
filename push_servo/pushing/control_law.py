"""Image-based polar control law with the forward-motion limits of P1.

- P1 eq. (24)-(25): ``v = k_rho rho_bar cos(alpha_bar)`` and
  ``omega = k_phi phi_bar - k_alpha alpha_bar`` on the measured (image)
  state ``x_bar = [rho_bar, alpha_bar, phi_bar]``.
- P1 eq. (42): the forward-motion conditions ``|alpha_bar| <= pi/2`` and
  ``|psi_bar| <= pi/2`` with ``psi_bar = phi_bar - alpha_bar`` (wrapped);
  they are checked and reported, not enforced (the push direction chosen
  in ``push_direction`` makes them hold at the start).
- ``v`` is never negative: a pushed object cannot be pulled (P1 Remark 1),
  so ``v`` is clipped at 0.
- P1 eq. (43)-(44): ``|omega| <= v / r`` with ``r = ||r_L||`` when turning
  left (``omega > 0``) and ``||r_R||`` when turning right, enforced by
  saturating ``omega``. In the image, ``v`` is in px/s, so ``r`` must be the
  image distance ``r_bar`` (px) from the mass centre to the pushing point;
  the bound is then a ratio of image quantities, as in P1 eq. (47).

Units: ``rho_bar`` px, angles rad, ``v`` px/s, ``omega`` rad/s.
"""

import dataclasses
import math

import numpy as np

from push_servo.pushing.allocation import perp
from push_servo.pushing.polar_state import wrap_angle


@dataclasses.dataclass
class PolarGains:
    """Positive gains of P1 eq. (24)-(25)."""

    k_rho: float = 0.2
    k_alpha: float = 0.7
    k_phi: float = 0.4
    terminal_rho: float = 0.0
    """Range (units of rho) below which omega turns the object straight to
    the goal's heading, ``omega = -k_alpha phi`` (blended in from twice
    this range); 0 keeps P1's law throughout. See ``polar_control``."""


@dataclasses.dataclass
class ForwardMotionCheck:
    """P1 eq. (42) evaluated on one measured state."""

    alpha_bar: float
    psi_bar: float
    alpha_ok: bool
    psi_ok: bool

    @property
    def ok(self) -> bool:
        return self.alpha_ok and self.psi_ok


@dataclasses.dataclass
class ControlCommand:
    """Output of ``saturated_control``."""

    v: float
    """Linear speed along the motion direction, >= 0 (px/s)."""
    omega: float
    """Angular speed after the eq. (43) saturation (rad/s)."""
    v_raw: float
    """Eq. (24) before clipping at 0."""
    omega_raw: float
    """Eq. (25) before saturation."""
    r: float
    """The eq. (44) distance used for the bound (px; inf if omega == 0)."""
    saturated: bool
    """True if ``omega`` was reduced to satisfy eq. (43)."""
    forward: ForwardMotionCheck
    """Eq. (42) on the measured state."""

    @property
    def omega_ratio(self) -> float:
        """``|omega| / (v / r)``; <= 1 when eq. (43) holds (0 if idle)."""
        return omega_bound_ratio(v=self.v, omega=self.omega, r=self.r)


def forward_motion_conditions(*, x_bar) -> ForwardMotionCheck:
    """Checks P1 eq. (42) on ``x_bar = [rho_bar, alpha_bar, phi_bar]``."""
    alpha = float(x_bar[1])
    psi = float(wrap_angle(angle=x_bar[2] - x_bar[1]))
    half_pi = 0.5 * math.pi
    return ForwardMotionCheck(
        alpha_bar=alpha,
        psi_bar=psi,
        alpha_ok=abs(alpha) <= half_pi,
        psi_ok=abs(psi) <= half_pi,
    )


def polar_control(*, x_bar, gains: PolarGains):
    """P1 eq. (24)-(25), raw: returns ``(v, omega)`` (v may be < 0).

    Our terminal mode (``gains.terminal_rho`` > 0, not in P1): close to the
    goal, alpha is the direction to a point a few pixels away, and P1's
    law turns the object by degrees to take out a millimetre of lateral
    offset; every degree of heading then costs travel that is no longer
    there (``|omega| <= v / r``). Below ``terminal_rho`` the law turns the
    object to the goal heading instead and leaves the lateral offset
    (``rho sin(alpha)``, small by then).
    """
    rho, alpha, phi = (float(c) for c in x_bar)
    v = gains.k_rho * rho * math.cos(alpha)
    omega = gains.k_phi * phi - gains.k_alpha * alpha
    if gains.terminal_rho > 0.0:
        # 1 at rho <= terminal_rho, 0 from twice that, smooth in between.
        s = min(max(2.0 - rho / gains.terminal_rho, 0.0), 1.0)
        w = s * s * (3.0 - 2.0 * s)
        omega = (1.0 - w) * omega - w * gains.k_alpha * phi
    return v, omega


def bound_distance(*, omega, r_left, r_right):
    """P1 eq. (44): the pushing-point distance that limits ``omega``."""
    if omega > 0.0:
        return float(r_left)
    if omega < 0.0:
        return float(r_right)
    return math.inf


def pusher_levers(*, G, y, p_img, lever="norm"):
    """The eq. (44) distances ``(r_L, r_R)`` of the two image pushing points.

    ``"norm"`` is P1's ``||P - G||``. ``"lateral"`` is ``|(z x r)^T y|``:
    by eq. (5) a pusher's speed along ``y`` is ``v + omega (z x r)^T y``,
    so ``|omega| <= v / r_lateral`` keeps it pushing.
    """
    r = np.asarray(p_img, float) - np.asarray(G, float)
    if lever == "norm":
        return tuple(np.linalg.norm(r, axis=1))
    return tuple(np.abs(perp(r=r) @ np.asarray(y, float)))


def omega_bound_ratio(*, v, omega, r):
    """``|omega| r / v``: eq. (43) holds iff this is <= 1."""
    if omega == 0.0:
        return 0.0
    if v <= 0.0:
        return math.inf
    return abs(omega) * r / v


def saturated_control(
    *, x_bar, gains: PolarGains, r_left, r_right
) -> ControlCommand:
    """Eq. (24)-(25) with ``v >= 0`` and the eq. (43)-(44) saturation.

    Args:
        x_bar: measured state ``[rho_bar, alpha_bar, phi_bar]``.
        gains: the control gains.
        r_left: ``||r_L||``, image distance from ``G`` to the left pushing
            point (px); ``math.inf`` disables the bound for left turns.
        r_right: ``||r_R||`` likewise for right turns.
    """
    v_raw, omega_raw = polar_control(x_bar=x_bar, gains=gains)
    v = max(0.0, v_raw)
    r = bound_distance(omega=omega_raw, r_left=r_left, r_right=r_right)
    if not math.isfinite(r):
        limit = math.inf
    else:
        limit = v / r if r > 0.0 else 0.0
    omega = float(np.clip(omega_raw, -limit, limit))
    return ControlCommand(
        v=v,
        omega=omega,
        v_raw=v_raw,
        omega_raw=omega_raw,
        r=r,
        saturated=abs(omega) < abs(omega_raw),
        forward=forward_motion_conditions(x_bar=x_bar),
    )


REFERENCES = ("centre", "pushers")


def check_reference(reference: str) -> str:
    """Validates the name of a unicycle reference point."""
    if reference not in REFERENCES:
        raise ValueError(
            f"reference must be one of {REFERENCES}, not {reference!r}"
        )
    return reference


def reference_point(*, pushing_obj, reference: str) -> np.ndarray:
    """The object-fixed point P1's unicycle model moves (object coords).

    ``"centre"``: the box centre ``G`` (P1). ``"pushers"``: the midpoint of
    the two pushing points ``pushing_obj`` (``(2, 2)``, a
    ``PushPlan.p_obj``). Two pushers that only push along ``y`` drive the
    box like the two wheels of a differential drive: the point midway
    between them moves along ``y`` and the box turns about it, so with
    this reference the unicycle model of eq. (7) holds for the real
    contact, while with ``G`` it needs the pushers to slide sideways along
    the face (eq. 5).
    """
    if reference == "pushers":
        pts = np.asarray(pushing_obj, float).reshape(2, 2)
        if np.all(np.isfinite(pts)):
            return pts.mean(axis=0)
    return np.zeros(2)
