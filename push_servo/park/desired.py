"""An arm's desired point between two supervisor updates, for 500 Hz.

The torque controllers read each arm's ``X_sd`` and ``Xdot_sd`` at every
tick: the visual position (P2 eq. 8) of ``motion.desired_point`` at the
tick's time, and that position's central difference along the desired
3-D velocity. :class:`DesiredPath` is that computation with everything
that stays fixed between two updates (the phase, the segment or the push
law's point and velocity, the virtual cameras) read out of the state
once per update, so that a tick does only what moves with time: the same
operations in the same order on the same numbers as ``desired_point``,
``visual_position_of_point`` and the difference, on Python floats (but
for eq. 2's product with R_VCl, which NumPy makes, and which is left out
for V = Cl, the default, where it gives a finite point back but for the
sign of a zero coordinate, which no X depends on), so the same
result to the bit (``tests/park/test_supervisor_desired.py``).
While the point cannot move (features lost, or the segment has ended:
then it stays ended for any later time of the update, and its point is
the segment's end) the first such result is kept for the later times.
"""

import math

import numpy as np

from push_servo.park.motion import min_jerk
from push_servo.park.phases import Phase
from push_servo.stereo.visual_space import _cos_sin

_H = 1e-4
"""The central difference's step along the 3-D velocity (s)."""

NO_DESIRED = (0.0,) * 6
"""(X_sd, Xdot_sd) while an arm has no desired point."""


class DesiredPath:
    """(X_sd, Xdot_sd) of one arm at any time of one update (module
    docstring).

    Args:
        state: the fields ``t_last``, ``enabled``, ``phase``, ``clock``
            of the supervisor's state.
        arm: the fields ``pd``, ``vd``, ``p0``, ``p1``, ``t0``, ``T`` of
            the arm's state.
        cameras: the nominal virtual cameras (``VirtualCameras``).
    """

    __slots__ = (
        "_t_last",
        "_enabled",
        "_moving",
        "_clock",
        "_a",
        "_b",
        "_t0",
        "_T",
        "_R_T",
        "_camera",
        "_kept",
        "_kept_from",
    )

    def __init__(self, *, state, arm, cameras):
        self._t_last = state.t_last
        self._enabled = state.enabled
        # TURN and PUSH: the point moves on from the update's pd with vd;
        # else along the segment p0 + s (p1 - p0).
        self._moving = state.phase in (Phase.PUSH, Phase.TURN)
        self._clock = state.clock
        if self._moving:
            self._a = tuple(arm.pd.tolist())
            self._b = tuple(arm.vd.tolist())
        else:
            self._a = tuple(arm.p0.tolist())
            self._b = tuple((arm.p1 - arm.p0).tolist())
        self._t0 = arm.t0
        self._T = max(arm.T, 1e-6)
        # None for V = Cl (R_VCl the identity, the default): p_V = p is
        # what the product gives for a finite p (x 1 + y 0 + z 0 = x, but
        # for the sign of a zero x, which eq. 8 never shows: x - o11).
        R = cameras.R_VCl
        self._R_T = None if np.array_equal(R, np.eye(3)) else R.T
        c, s = _cos_sin(cameras.theta)
        self._camera = (
            c,
            s,
            cameras.o11,
            cameras.o12,
            cameras.o21,
            cameras.o22,
            cameras.f_beta,
            cameras.lam,
            cameras.cx,
            cameras.cy,
        )
        self._kept = None
        self._kept_from = math.inf

    def at(self, t: float) -> tuple[float, ...]:
        """(X_sd, Xdot_sd) at time ``t`` [px, px/s], six floats;
        ``NO_DESIRED`` for a point at the origin or not finite."""
        if t >= self._kept_from:
            return self._kept
        dt = t - self._t_last
        if not self._enabled:
            dt = 0.0
        a, b = self._a, self._b
        fixed = -math.inf if not self._enabled else None
        if self._moving:
            p = (a[0] + b[0] * dt, a[1] + b[1] * dt, a[2] + b[2] * dt)
            pdot = b
        else:
            clock = self._clock + dt
            T = self._T
            s, ds = min_jerk((clock - self._t0) / T)
            if clock - self._t0 >= T:
                ds = 0.0
                if fixed is None:
                    fixed = t
            p = (a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2])
            k = ds / T
            pdot = (k * b[0], k * b[1], k * b[2])
        result = self._evaluate(p, pdot)
        if fixed is not None:
            self._kept, self._kept_from = result, fixed
        return result

    def _evaluate(self, p, pdot) -> tuple[float, ...]:
        if not all(map(math.isfinite, p)) or not any(p):
            return NO_DESIRED
        X = self._visual(p)
        if not any(pdot):
            # p + h pdot = p - h pdot = p: the difference is 0 exactly.
            return (*X, 0.0, 0.0, 0.0)
        h = _H
        plus = self._visual(
            (p[0] + h * pdot[0], p[1] + h * pdot[1], p[2] + h * pdot[2])
        )
        minus = self._visual(
            (p[0] - h * pdot[0], p[1] - h * pdot[1], p[2] - h * pdot[2])
        )
        h2 = 2 * h
        return (
            *X,
            (plus[0] - minus[0]) / h2,
            (plus[1] - minus[1]) / h2,
            (plus[2] - minus[2]) / h2,
        )

    def _visual(self, p) -> tuple[float, float, float]:
        """``visual_position_of_point``'s operations (eq. 8 via eq. 2)."""
        if self._R_T is None:
            x, y, z = p
        else:
            x, y, z = (np.array(p) @ self._R_T).tolist()
        c, s, o11, o12, o21, o22, f_beta, lam, cx, cy = self._camera
        a1, b1 = x - o11, z - o12
        k1 = f_beta / (lam - y)
        a2, b2 = y - o21, z - o22
        k2 = f_beta / (x + lam)
        return (
            k1 * (c * a1 - s * b1) + cx,
            k2 * (c * a2 - s * b2) + cx,
            k2 * (s * a2 + c * b2) + cy,
        )
