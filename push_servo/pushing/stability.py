"""Stability analysis of P1 sec. 3.2-3.4: the T bounds, P and the conditions.

- ``closed_loop_matrix``: the linearised closed loop ``A`` of P1 eq. (28).
- ``lyapunov_p``: ``P`` in closed form (P1 eq. 31-32), the solution of
  ``A^T P + P A = -I``. The entries ``p11, p22, p23, p33`` are as printed
  in P1; the printed ``p12`` and ``p13`` have the sign of their
  ``(T_phi k_phi)^2`` term flipped (they only matter when ``T_0 != 0``).
  With ``a = T_alpha k_alpha``, ``p = T_phi k_phi``, ``r = T_rho k_rho``,
  ``t = T_0 k_phi`` the correct entries (checked symbolically and against
  ``solve_lyapunov``) are

      p12 = t (a^2 - 2 a p - p^2 + p r) / a
      p13 = t (-a^2 + 2 a p + a r + p^2) / a

  ``lyapunov_p_as_printed`` keeps P1's text for comparison.
- ``solve_lyapunov``: the Lyapunov equation solved with Kronecker products
  (numpy only).
- Conditions (26), (29), (30), (45), (46) as signed margins (> 0 holds).
- ``measure_t_bounds``: the functions ``T_rho, T_alpha, T_phi, T_0`` of
  P1 eq. (8)-(12) measured along a run from world-plane and image states,
  with the singular cases of eq. (22)-(23).

A remark on condition (30). ``A`` is block lower-triangular, so
``lambda_rho = -k_rho T_rho`` is an eigenvalue with a real eigenvector
``w``; from ``A^T P + P A = -I``, ``w^T P w / w^T w = 1 / (2 k_rho T_rho)``,
hence ``lambda_max(P) >= 1 / (2 k_rho T_rho)`` and
``4 k_rho T_rho^max lambda_max(P) >= 2 T_rho^max / T_rho >= 2``: condition
(30) as printed cannot hold for any gains (``condition_30_lower_bound``).
The paper's sec. 3.5 value ``lambda_max(P) = 0.733`` is below this bound.

Units: the closed loop (27) applies the commanded image speed ``v`` (px/s)
as world speed. We express world lengths in the unit ``c`` metres, where
``c`` (m/px) is the world speed produced per commanded image speed, so
``T_rho = c rho_bar / rho`` and ``T_0 = c phi_bar / rho`` (``rho`` in m). P1
sec. 3.5 uses ``c = 1 mm/px`` (``T_rho`` in px/mm).
"""

import dataclasses
import math

import numpy as np

from push_servo.pushing.control_law import PolarGains

_EPS_ALPHA = math.radians(5.0)


@dataclasses.dataclass
class TBounds:
    """Lower and upper bounds of the T functions, P1 eq. (9)-(12)."""

    t_rho_min: float = 1.0
    t_rho_max: float = 1.0
    t_alpha_min: float = 1.0
    t_alpha_max: float = 1.0
    t_phi_min: float = 1.0
    t_phi_max: float = 1.0
    t_0_min: float = 0.0
    t_0_max: float = 0.0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def closed_loop_matrix(
    *, gains: PolarGains, t_rho=1.0, t_alpha=1.0, t_phi=1.0, t_0=0.0
):
    """``A`` of P1 eq. (28)."""
    r = t_rho * gains.k_rho
    a = t_alpha * gains.k_alpha
    p = t_phi * gains.k_phi
    t = t_0 * gains.k_phi
    return np.array([[-r, 0.0, 0.0], [t, r - a, p], [t, -a, p]])


def solve_lyapunov(*, A, Q=None):
    """Solves ``A^T P + P A = -Q`` (default ``Q = I``) by Kronecker products.

    With row-major ``vec``, ``vec(A^T P) = (A^T kron I) vec(P)`` and
    ``vec(P A) = (I kron A^T) vec(P)``.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    Q = np.eye(n) if Q is None else np.asarray(Q, dtype=float)
    eye = np.eye(n)
    M = np.kron(A.T, eye) + np.kron(eye, A.T)
    P = np.linalg.solve(M, -Q.reshape(-1)).reshape(n, n)
    return 0.5 * (P + P.T)


def _p_common(gains, t_rho, t_alpha, t_phi, t_0):
    a = t_alpha * gains.k_alpha
    p = t_phi * gains.k_phi
    r = t_rho * gains.k_rho
    t = t_0 * gains.k_phi
    N = a - p - r  # eq. (32)
    p11 = (t * t * (a + p) + a * p * N) / a
    p22 = a * a + p * p + p * r
    p23 = -a * a - p * p + a * r
    p33 = (a - r) ** 2 + p * p + p * r
    return a, p, r, t, N, p11, p22, p23, p33


def _assemble(scale, p11, p12, p13, p22, p23, p33):
    return scale * np.array([[p11, p12, p13], [p12, p22, p23], [p13, p23, p33]])


def lyapunov_p(
    *, gains: PolarGains, t_rho=1.0, t_alpha=1.0, t_phi=1.0, t_0=0.0
):
    """``P`` of P1 eq. (31)-(32) with corrected ``p12``, ``p13``."""
    a, p, r, t, N, p11, p22, p23, p33 = _p_common(
        gains, t_rho, t_alpha, t_phi, t_0
    )
    p12 = t * (a * a - 2 * a * p - p * p + p * r) / a
    p13 = t * (-a * a + 2 * a * p + a * r + p * p) / a
    return _assemble(1.0 / (2 * p * r * N), p11, p12, p13, p22, p23, p33)


def lyapunov_p_as_printed(
    *, gains: PolarGains, t_rho=1.0, t_alpha=1.0, t_phi=1.0, t_0=0.0
):
    """``P`` exactly as printed in P1 eq. (31) (wrong when ``T_0 != 0``)."""
    a, p, r, t, N, p11, p22, p23, p33 = _p_common(
        gains, t_rho, t_alpha, t_phi, t_0
    )
    p12 = t * (p * r + (a - p) ** 2) / a
    p13 = t * (a * r - (a - p) ** 2) / a
    return _assemble(1.0 / (2 * p * r * N), p11, p12, p13, p22, p23, p33)


def lambda_max(*, P) -> float:
    """Largest eigenvalue of the symmetric ``P``."""
    return float(np.linalg.eigvalsh(0.5 * (P + P.T))[-1])


def condition_26(*, gains: PolarGains, bounds: TBounds) -> float:
    """Margin of P1 eq. (26); local exponential stability if > 0."""
    return bounds.t_alpha_min * gains.k_alpha - (
        bounds.t_phi_max * gains.k_phi + bounds.t_rho_max * gains.k_rho
    )


def condition_29(*, gains: PolarGains, t_rho, t_alpha, t_phi) -> float:
    """Margin of P1 eq. (29) at one value of T (``N`` of eq. 32)."""
    return t_alpha * gains.k_alpha - t_phi * gains.k_phi - t_rho * gains.k_rho


def condition_30(*, gains: PolarGains, bounds: TBounds, lambda_max_p) -> float:
    """Margin of P1 eq. (30): ``1 - 4 k_rho T_rho^max lambda_max(P)``."""
    return 1.0 - 4.0 * gains.k_rho * bounds.t_rho_max * float(lambda_max_p)


def condition_30_lower_bound(*, gains: PolarGains, t_rho) -> float:
    """``1 / (2 k_rho T_rho)``: a lower bound of ``lambda_max(P)``.

    See the module note; it makes the margin of eq. (30) at most -1.
    """
    return 1.0 / (2.0 * gains.k_rho * t_rho)


def condition_45(
    *, gains: PolarGains, bounds: TBounds, rho_bar_plus, r_bar, eps_alpha
) -> float:
    """Margin of P1 eq. (45) for a given ``rho_bar_+`` and ``r_bar`` (px).

    ``eps_alpha * (T_rho^min k_rho rho_bar_+ / r_bar - k_alpha)
    - pi/2 |2 k_phi - k_alpha|``.
    """
    right = eps_alpha * (
        bounds.t_rho_min * gains.k_rho * rho_bar_plus / r_bar - gains.k_alpha
    )
    return right - 0.5 * math.pi * abs(2 * gains.k_phi - gains.k_alpha)


def condition_46(*, gains: PolarGains, bounds: TBounds) -> float:
    """Margin of P1 eq. (46): ``2(k_rho T_rho^min + k_phi T_phi^min)
    - k_alpha T_alpha^max``."""
    return (
        2.0 * (gains.k_rho * bounds.t_rho_min + gains.k_phi * bounds.t_phi_min)
        - gains.k_alpha * bounds.t_alpha_max
    )


def linearised_eigenvalues(
    *, gains: PolarGains, t_rho=1.0, t_alpha=1.0, t_phi=1.0
):
    """P1 eq. (48): ``(lambda_rho, lambda_alpha, lambda_phi)`` (complex)."""
    r = t_rho * gains.k_rho
    p = t_phi * gains.k_phi
    N = condition_29(gains=gains, t_rho=t_rho, t_alpha=t_alpha, t_phi=t_phi)
    root = np.sqrt(complex(N * N - 4 * r * p))
    return -r, (-N - root) / 2, (-N + root) / 2


def check_conditions(
    *,
    gains: PolarGains,
    bounds: TBounds,
    lambda_max_p,
    rho_bar_plus=None,
    r_bar=None,
    eps_alpha=_EPS_ALPHA,
) -> dict:
    """Margins and verdicts of conditions (26), (30), (46) and (45).

    Condition (45) is evaluated only if ``rho_bar_plus`` and ``r_bar`` are
    given. Returns ``{"26": {"margin": m, "holds": m > 0}, ...}``.
    """
    margins = {
        "26": condition_26(gains=gains, bounds=bounds),
        "30": condition_30(
            gains=gains, bounds=bounds, lambda_max_p=lambda_max_p
        ),
        "46": condition_46(gains=gains, bounds=bounds),
    }
    if rho_bar_plus is not None and r_bar is not None:
        margins["45"] = condition_45(
            gains=gains,
            bounds=bounds,
            rho_bar_plus=rho_bar_plus,
            r_bar=r_bar,
            eps_alpha=eps_alpha,
        )
    return {
        k: {"margin": float(m), "holds": bool(m > 0.0)}
        for k, m in margins.items()
    }


@dataclasses.dataclass
class TMeasurement:
    """T functions measured along a run (NaN where a sample is excluded)."""

    bounds: TBounds
    t_rho: np.ndarray
    t_alpha: np.ndarray
    t_phi: np.ndarray
    t_0: np.ndarray
    phi_singular: np.ndarray
    """Samples with ``|phi| < phi_eps`` (eq. 22-23 singular branch)."""
    lambda_max_p: np.ndarray
    """``lambda_max(P(T))`` per non-singular sample (``T_0 = 0``; NaN at
    excluded samples; inf where eq. 29 fails and ``P`` does not exist)."""

    @property
    def lambda_max_p_max(self) -> float:
        values = self.lambda_max_p[np.isfinite(self.lambda_max_p)]
        return float(values.max()) if values.size else math.nan


def _lambda_max_or_inf(gains, t_rho, t_alpha, t_phi, t_0):
    N = condition_29(gains=gains, t_rho=t_rho, t_alpha=t_alpha, t_phi=t_phi)
    if N <= 0.0 or t_alpha <= 0.0 or t_phi <= 0.0 or t_rho <= 0.0:
        return math.inf
    P = lyapunov_p(
        gains=gains, t_rho=t_rho, t_alpha=t_alpha, t_phi=t_phi, t_0=t_0
    )
    return lambda_max(P=P)


def lambda_max_p_over_bounds(*, gains: PolarGains, bounds: TBounds) -> float:
    """Largest ``lambda_max(P(T))`` over the 16 corners of the T bounds.

    NaN ``T_0`` bounds (no singular sample) are taken as 0.
    """
    t0_lo = 0.0 if math.isnan(bounds.t_0_min) else bounds.t_0_min
    t0_hi = 0.0 if math.isnan(bounds.t_0_max) else bounds.t_0_max
    worst = -math.inf
    for t_rho in (bounds.t_rho_min, bounds.t_rho_max):
        for t_alpha in (bounds.t_alpha_min, bounds.t_alpha_max):
            for t_phi in (bounds.t_phi_min, bounds.t_phi_max):
                for t_0 in (t0_lo, t0_hi):
                    worst = max(
                        worst,
                        _lambda_max_or_inf(gains, t_rho, t_alpha, t_phi, t_0),
                    )
    return worst


def _range(values):
    values = np.asarray(values)[np.isfinite(values)]
    if values.size == 0:
        return math.nan, math.nan
    return float(values.min()), float(values.max())


def measure_t_bounds(
    *,
    x_world,
    x_image,
    length_unit_m=1.0,
    gains: PolarGains | None = None,
    rho_eps=1e-9,
    alpha_eps=1e-3,
    phi_eps=1e-3,
    phi_bar_eps=1e-9,
) -> TMeasurement:
    """Measures ``T`` of P1 eq. (8) along a run, with eq. (22)-(23).

    Args:
        x_world: ``(n, 3)`` world states ``[rho (m), alpha, phi]``.
        x_image: ``(n, 3)`` image states ``[rho_bar (px), alpha, phi]``.
        length_unit_m: ``c`` (m/px), scalar or ``(n,)``; see module note.
        gains: if given, ``lambda_max(P(T))`` is evaluated per sample.
        rho_eps: samples with ``rho`` (in units ``c``) below this are
            excluded from ``T_rho`` (the limit of eq. 17 needs ``H``).
        alpha_eps: samples with ``|alpha| < alpha_eps`` are excluded from
            ``T_alpha`` (the limit of eq. 19 needs ``H``).
        phi_eps: the threshold ``phi_0`` of eq. (22)-(23): ``|phi| <
            phi_eps`` is the singular case, where ``T_0 = phi_bar / rho``
            (0 if ``|phi_bar| < phi_bar_eps``) and ``T_phi`` is excluded
            (its eq. 22 value depends on the scale of ``H``, which P1 does
            not fix). Elsewhere ``T_phi = phi_bar / phi`` and ``T_0 = 0``.

    The reported ``t_0`` range is taken over the singular samples only
    (``T_0`` is identically 0 elsewhere); it is NaN if there are none.
    """
    xw = np.asarray(x_world, dtype=float)
    xi = np.asarray(x_image, dtype=float)
    c = np.broadcast_to(np.asarray(length_unit_m, dtype=float), xw[:, 0].shape)
    rho = xw[:, 0] / c
    with np.errstate(divide="ignore", invalid="ignore"):
        t_rho = np.where(rho > rho_eps, xi[:, 0] / rho, np.nan)
        t_alpha = np.where(
            np.abs(xw[:, 1]) >= alpha_eps, xi[:, 1] / xw[:, 1], np.nan
        )
        singular = np.abs(xw[:, 2]) < phi_eps
        t_phi = np.where(singular, np.nan, xi[:, 2] / xw[:, 2])
        t_0 = np.where(
            singular & (np.abs(xi[:, 2]) >= phi_bar_eps) & (rho > rho_eps),
            xi[:, 2] / rho,
            0.0,
        )
    t_0_sing = np.where(singular, t_0, np.nan)
    lam = np.full(xw.shape[0], np.nan)
    if gains is not None:
        ok = np.isfinite(t_rho) & np.isfinite(t_alpha) & np.isfinite(t_phi)
        for i in np.flatnonzero(ok):
            lam[i] = _lambda_max_or_inf(
                gains, t_rho[i], t_alpha[i], t_phi[i], 0.0
            )
    r_lo, r_hi = _range(t_rho)
    a_lo, a_hi = _range(t_alpha)
    p_lo, p_hi = _range(t_phi)
    z_lo, z_hi = _range(t_0_sing)
    bounds = TBounds(r_lo, r_hi, a_lo, a_hi, p_lo, p_hi, z_lo, z_hi)
    return TMeasurement(
        bounds=bounds,
        t_rho=t_rho,
        t_alpha=t_alpha,
        t_phi=t_phi,
        t_0=t_0,
        phi_singular=singular,
        lambda_max_p=lam,
    )
