"""The direction to push (P1 sec. 4), restricted to pushable directions.

P1 chooses the object-fixed motion direction ``y`` once, before pushing, as
the one that minimises the Lyapunov function ``V = x^T P x`` of Theorem 2 at
the initial state. Only ``alpha_bar`` depends on the choice (``rho_bar`` does
not, and ``phi_bar`` hardly: exactly so under an affine view); the unknown
``T`` is replaced by ``I`` (eq. 54), so ``P`` has ``p12 = p13 = 0`` and

    V(x_bar) ~= p11 rho^2 + p33 phi^2 + p22 alpha^2 + 2 p23 alpha phi  (55)

whose minimiser over ``alpha_bar`` is eq. (57). The minimisation is subject
to the forward-motion conditions (53) = (42): ``|alpha_bar| <= pi/2`` and
``|psi_bar| <= pi/2`` with ``psi_bar = phi_bar - alpha_bar``.

A box is not the smooth convex object P1 assumes: a direction ``y`` can be
pushed only if some face's inward normal ``n`` lies inside the friction cone
around ``y``, ``|angle(y, n)| < atan(mu)`` (eq. 59), and both pushing points
(eq. 60-61) lie on that face (``pushing_points``). With ``mu < 1`` that
leaves four cones of half-angle ``atan(mu)`` around the box axes. So we do
not apply eq. (57) directly; we sample the object-fixed direction ``theta``
(``y_obj = (cos theta, sin theta)`` in the frame of
``polar_state.canonical_corners``) over the circle, compute the true image
state ``x_bar(theta)`` of each candidate from the current and target
corners, keep the candidates that are pushable, satisfy (53) and (if a
``reachable`` predicate is given, e.g. by the scene for the two arms) are
reachable, and take the one of least ``V``. A short golden-section search
around the best sample refines it when the neighbourhood is feasible. When
the unconstrained optimum is feasible this reproduces eq. (57) (up to the
small dependence of ``phi_bar`` on ``y`` under perspective, which the
sampled cost includes and eq. 57 ignores); otherwise it returns the best
feasible direction, typically on the edge of a friction cone.

Nothing feasible is reported as ``PushDirection.feasible == False`` with a
``reason``.
"""

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.polar_state import (
    polar_state_from_corners,
    wrap_angle,
)
from push_servo.pushing.pushing_points import (
    DEFAULT_DELTA_GAMMA,
    PushingPoints,
    box_pushing_points,
)
from push_servo.pushing.stability import lyapunov_p

_GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)


def cost_matrix(*, gains: PolarGains):
    """``P`` of eq. (31) with ``T = I`` (eq. 54)."""
    return lyapunov_p(gains=gains)


def lyapunov_cost(*, x_bar, gains: PolarGains):
    """P1 eq. (55): ``x_bar^T P x_bar`` with ``T = I``; ``(..., 3)``."""
    x = np.asarray(x_bar, dtype=float)
    P = cost_matrix(gains=gains)
    return np.einsum("...i,ij,...j->...", x, P, x)


def optimal_alpha(*, phi_bar, gains: PolarGains):
    """P1 eq. (57): the unconstrained minimiser of (55) over alpha_bar."""
    kr, ka, kp = gains.k_rho, gains.k_alpha, gains.k_phi
    return (
        phi_bar * (kp * kp - ka * kr + ka * ka) / (kp * kp + kp * kr + ka * ka)
    )


def forward_motion_mask(*, x_bar):
    """P1 eq. (53): ``alpha^2 <= pi^2/4`` and ``psi^2 <= pi^2/4``."""
    x = np.asarray(x_bar, dtype=float)
    psi = wrap_angle(angle=x[..., 2] - x[..., 1])
    half_pi = 0.5 * math.pi
    return (np.abs(x[..., 1]) <= half_pi) & (np.abs(psi) <= half_pi)


def minimise_cost_numeric(
    *, rho_bar, phi_bar, gains: PolarGains, n=4001, iterations=60
):
    """Minimises (55) over ``alpha_bar`` numerically, subject to (53).

    A dense grid over the feasible interval then golden-section refinement;
    a check of eq. (57) that does not use its algebra.
    """
    half_pi = 0.5 * math.pi
    lo = max(-half_pi, phi_bar - half_pi)
    hi = min(half_pi, phi_bar + half_pi)
    if lo > hi:
        return math.nan

    def cost(alpha):
        x = np.stack(
            np.broadcast_arrays(rho_bar, alpha, phi_bar), axis=-1
        ).astype(float)
        return lyapunov_cost(x_bar=x, gains=gains)

    grid = np.linspace(lo, hi, n)
    k = int(np.argmin(cost(grid)))
    a = grid[max(k - 1, 0)]
    b = grid[min(k + 1, n - 1)]
    return _golden(lambda t: float(cost(t)), a, b, iterations)


def _golden(f, a, b, iterations):
    c = b - _GOLDEN * (b - a)
    d = a + _GOLDEN * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iterations):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - _GOLDEN * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + _GOLDEN * (b - a)
            fd = f(d)
    return 0.5 * (a + b)


@dataclasses.dataclass
class PushDirection:
    """Result of ``choose_push_direction``."""

    feasible: bool
    reason: str
    theta: float
    """Angle of ``y_obj`` from the object ``+x`` axis (rad; NaN if none)."""
    y_obj: np.ndarray
    """Unit motion direction in object coordinates."""
    x_bar: np.ndarray
    """Initial image state ``[rho_bar, alpha_bar, phi_bar]`` for it."""
    cost: float
    """``V(x_bar)`` of eq. (55)."""
    pushing: PushingPoints | None
    """Pushing points in object coordinates (None when unrestricted)."""
    thetas: np.ndarray
    """All sampled candidate angles."""
    candidate_x_bar: np.ndarray
    """``(n, 3)`` image state of every candidate."""
    candidate_cost: np.ndarray
    pushable: np.ndarray
    """Eq. (59) holds and both points on one face (all True if ``mu`` is
    None)."""
    forward: np.ndarray
    """Eq. (53) holds."""
    reachable: np.ndarray
    """The caller's predicate holds (all True if none was given)."""

    @property
    def feasible_mask(self) -> np.ndarray:
        return self.pushable & self.forward & self.reachable


def pushing_for_direction(*, theta, size, mu, delta_gamma, max_lever=None):
    """``(pushable, PushingPoints)`` of the box for the motion direction at
    angle ``theta`` (rad, object coordinates): pushable if eq. (58)-(61)
    find both points on one face."""
    y_obj = np.array([math.cos(theta), math.sin(theta)])
    pts = box_pushing_points(
        size=size,
        y_obj=y_obj,
        mu=mu,
        delta_gamma=delta_gamma,
        max_lever=max_lever,
    )
    ok = pts.feasible and pts.face_left == pts.face_right
    return ok, pts


def choose_push_direction(
    *,
    corners,
    target_corners,
    gains: PolarGains,
    size=(1.0, 1.0),
    mu=None,
    delta_gamma=DEFAULT_DELTA_GAMMA,
    max_lever=None,
    reachable: Callable[..., bool] | None = None,
    n_samples=720,
    refine=True,
    y_down=True,
) -> PushDirection:
    """Chooses the motion direction of least eq. (55) cost; see module note.

    Args:
        corners: ``(4, 2)`` current ordered top-face corners (pixels).
        target_corners: ``(4, 2)`` corners in the target image.
        gains: the control gains (they define ``P``).
        size: the canonical rectangle of the object frame (the box's
            nominal size for metric object coordinates).
        mu: pusher-box friction coefficient; ``None`` means an object that
            can be pushed in any direction (no eq. 59 restriction and no
            pushing points), as in P1 sec. 3.5 and 4.
        delta_gamma: the eq. (60)-(61) margin (rad).
        max_lever: optional bound on the pushing points' distance from the
            motion axis (``box_pushing_points``).
        reachable: optional ``reachable(y_obj=..., p_left=..., p_right=...)
            -> bool`` with object-coordinate arguments (``p_left`` and
            ``p_right`` are None when ``mu`` is None).
        n_samples: number of sampled directions over the circle.
        refine: golden-section refinement around the best sample.
        y_down: pixel convention of the corners.
    """
    thetas = np.linspace(0.0, 2.0 * math.pi, n_samples, endpoint=False)
    y_objs = np.stack([np.cos(thetas), np.sin(thetas)], axis=1)

    def states(y):
        return polar_state_from_corners(
            corners=corners,
            target_corners=target_corners,
            y_obj=y,
            size=size,
            y_down=y_down,
        )

    x_bar = states(y_objs)
    cost = lyapunov_cost(x_bar=x_bar, gains=gains)
    forward = forward_motion_mask(x_bar=x_bar)
    pushable = np.ones(n_samples, dtype=bool)
    pushing = [None] * n_samples
    if mu is not None:
        for i, th in enumerate(thetas):
            pushable[i], pushing[i] = pushing_for_direction(
                theta=th,
                size=size,
                mu=mu,
                delta_gamma=delta_gamma,
                max_lever=max_lever,
            )
    reach = np.ones(n_samples, dtype=bool)
    if reachable is not None:
        for i in np.flatnonzero(pushable & forward):
            p = pushing[i]
            reach[i] = bool(
                reachable(
                    y_obj=y_objs[i],
                    p_left=None if p is None else p.p_left,
                    p_right=None if p is None else p.p_right,
                )
            )
    result = PushDirection(
        feasible=False,
        reason="",
        theta=math.nan,
        y_obj=np.full(2, np.nan),
        x_bar=np.full(3, np.nan),
        cost=math.nan,
        pushing=None,
        thetas=thetas,
        candidate_x_bar=x_bar,
        candidate_cost=cost,
        pushable=pushable,
        forward=forward,
        reachable=reach,
    )
    if not x_bar[0, 0] > 0.0:
        result.reason = "the object is at the target position (rho_bar = 0)"
        return result
    ok = result.feasible_mask
    if not ok.any():
        if not pushable.any():
            result.reason = "no direction is pushable (eq. 59)"
        elif not (pushable & forward).any():
            result.reason = (
                "no pushable direction satisfies the forward-motion "
                "conditions (eq. 53)"
            )
        else:
            result.reason = "no pushable, forward direction is reachable"
        return result
    idx = np.flatnonzero(ok)
    best = int(idx[np.argmin(cost[idx])])
    theta = float(thetas[best])
    if refine:
        theta = _refine(
            theta=theta,
            step=2.0 * math.pi / n_samples,
            states=states,
            gains=gains,
            accept=lambda th: _accept(
                th, states, size, mu, delta_gamma, max_lever, reachable
            ),
        )
    y_obj = np.array([math.cos(theta), math.sin(theta)])
    x_best = states(y_obj)
    result.feasible = True
    result.theta = theta
    result.y_obj = y_obj
    result.x_bar = x_best
    result.cost = float(lyapunov_cost(x_bar=x_best, gains=gains))
    if mu is not None:
        result.pushing = pushing_for_direction(
            theta=theta,
            size=size,
            mu=mu,
            delta_gamma=delta_gamma,
            max_lever=max_lever,
        )[1]
    return result


def _accept(theta, states, size, mu, delta_gamma, max_lever, reachable):
    y_obj = np.array([math.cos(theta), math.sin(theta)])
    if not forward_motion_mask(x_bar=states(y_obj)):
        return False
    p = None
    if mu is not None:
        ok, p = pushing_for_direction(
            theta=theta,
            size=size,
            mu=mu,
            delta_gamma=delta_gamma,
            max_lever=max_lever,
        )
        if not ok:
            return False
    if reachable is None:
        return True
    return bool(
        reachable(
            y_obj=y_obj,
            p_left=None if p is None else p.p_left,
            p_right=None if p is None else p.p_right,
        )
    )


def _refine(*, theta, step, states, gains, accept):
    def f(th):
        y = np.array([math.cos(th), math.sin(th)])
        return float(lyapunov_cost(x_bar=states(y), gains=gains))

    a, b = theta - step, theta + step
    if not (accept(a) and accept(b)):
        return theta
    t = _golden(f, a, b, 40)
    if accept(t) and f(t) <= f(theta):
        return t
    return theta
