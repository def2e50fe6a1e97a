"""Online estimate of the camera-to-robot rotation, P2 sec. II-E, eq. (15).

While the robot moves, its tool point T is known twice: in the world
(robot base) frame W from the robot's own forward kinematics, A_i = p_WT_i,
and in the left camera frame from triangulation, B_i = p_ClT_i. The two
sets are related by p_ClT = R_ClW p_WT + p_ClWo (P2 eq. 11, with P2's
R^b_Cl = R_ClW: "the orientation of wcf with respect to the left camera").

Which rotation does eq. (15) return? With M = sum (A_i - C_A)(B_i - C_B)^T
= U S V^T (numpy's ``svd`` convention, M = U @ diag(S) @ Vt), the printed
R = U diag(1, 1, det(U V^T)) V^T maximises sum a_i^T R b_i (a, b centred),
i.e. it is the best rotation taking B-vectors onto A-vectors,
a_i ~= R b_i. That is R_WCl (Cl -> W), the *transpose* of the R_ClW that
eq. (11)-(12) use. So this module computes R_ClW = V diag(1, 1, d) U^T with
d = det(V U^T) (the Kabsch solution for b_i ~= R a_i) and keeps the literal
formula as ``paper_eq15_rotation`` so that tests can show the relation
R_ClW = paper_eq15_rotation(A, B)^T.

Degenerate data: if the tool points are (nearly) collinear the rotation
about that line is unobservable. Planar data (the tool moving at a constant
height above the table) is fine: the det() correction handles it. The
estimator therefore measures the spread of the points along their second
principal axis and refuses to fit below a threshold.
"""

from __future__ import annotations

import collections
import dataclasses as dc
from typing import NamedTuple

import numpy as np


class RotationEstimate(NamedTuple):
    """A rotation estimate and its quality."""

    R_ClW: np.ndarray
    """3x3 orientation of W in Cl (p_Cl = R_ClW p_W + p_ClWo)."""

    residual_rms: float
    """RMS [m] of the centred fit residual (B_i - C_B) - R_ClW (A_i - C_A);
    ``inf`` if no fit has been made yet."""

    A_ClW: np.ndarray | None = None
    """3x3 map of the same window that the image Jacobian takes
    (``servo_map``: R_ClW, stretched along the depth where the nominal
    reconstruction is); None: no fit."""

    map_residual_rms: float = float("inf")
    """RMS [m] of the centred residual of ``A_ClW``."""


def _as_point_sets(p_WQ, p_ClQ):
    A = np.asarray(p_WQ, dtype=float).reshape(-1, 3)
    B = np.asarray(p_ClQ, dtype=float).reshape(-1, 3)
    if A.shape != B.shape:
        raise ValueError("p_WQ and p_ClQ must hold the same number of points")
    return A, B


def cross_covariance(*, p_WQ, p_ClQ):
    """P2 eq. (15): M = sum_i (A_i - C_A)(B_i - C_B)^T, A = p_WQ, B = p_ClQ."""
    A, B = _as_point_sets(p_WQ, p_ClQ)
    return (A - A.mean(axis=0)).T @ (B - B.mean(axis=0))


def paper_eq15_rotation(*, p_WQ, p_ClQ):
    """The formula printed after P2 eq. (15), literally.

    R = U diag(1, 1, det(U V^T)) V^T with U, V from SVD(M). As shown in the
    module docstring this is R_WCl (maps Cl-vectors to W-vectors), the
    transpose of the R_ClW needed by eq. (12).
    """
    U, _, Vt = np.linalg.svd(cross_covariance(p_WQ=p_WQ, p_ClQ=p_ClQ))
    d = np.sign(np.linalg.det(U @ Vt))
    return U @ np.diag([1.0, 1.0, d]) @ Vt


def fit_R_ClW(*, p_WQ, p_ClQ):
    """Least-squares R_ClW from point pairs, P2 eq. (15) (Kabsch).

    Args:
        p_WQ: (N, 3) points in the world frame (forward kinematics).
        p_ClQ: (N, 3) the same points in the left camera frame.

    Returns:
        R_ClW, the rotation minimising sum |(B_i - C_B) - R (A_i - C_A)|^2.
    """
    U, _, Vt = np.linalg.svd(cross_covariance(p_WQ=p_WQ, p_ClQ=p_ClQ))
    V = Vt.T
    d = np.sign(np.linalg.det(V @ U.T))
    return V @ np.diag([1.0, 1.0, d]) @ U.T


def stretch_along(*, k: float, r) -> np.ndarray:
    """``I + (k - 1) r r^T``: a stretch by ``k`` along the unit ``r``."""
    r = np.asarray(r, dtype=float)
    return np.eye(3) + (float(k) - 1.0) * np.outer(r, r)


def fit_depth_stretch(*, p_WQ, p_ClQ, min_spread, R_ClW=None, iterations=3):
    """``(R, k, r)``: the rotation and the stretch ``k`` along the viewing
    ray ``r`` (the left camera's, through the window's centroid) that
    best take the ways ``A_i - C_A`` onto ``B_i - C_B``, ``b ~= S(k, r) R
    a`` (``stretch_along``), alternating a Kabsch fit on the unstretched
    ways and the least-squares ``k``; ``k`` is 1 when the ways span less
    than ``min_spread`` (m, RMS) along the ray.

    Why: the nominal rig's focal lengths and principal points are off
    independently in the two cameras, so its reconstruction is a
    projective copy of the scene, stretched mostly along the viewing rays
    (the depth comes from the disparity, which the errors change most).
    Near one arm of shipped seed 6545 (a 513 px lens, the nominal rig 572
    / 626 px) the marker triangulated 1.77 m deep where it stood at 1.27
    m, and a way in depth showed about twice as long.

    ``R_ClW``: the window's own Kabsch fit (``fit_R_ClW``), if the caller
    has it; the alternation starts from it.
    """
    A, B = _as_point_sets(p_WQ, p_ClQ)
    a, b = A - A.mean(axis=0), B - B.mean(axis=0)
    r = B.mean(axis=0) / np.linalg.norm(B.mean(axis=0))
    R0 = fit_R_ClW(p_WQ=a, p_ClQ=b) if R_ClW is None else np.asarray(R_ClW)
    R, k = R0, 1.0
    for _ in range(iterations):
        x, y = a @ R.T @ r, b @ r
        if np.sqrt(np.mean(x**2)) < min_spread:
            return R0, 1.0, r
        k = float(x @ y / (x @ x))
        if not k > 0.0:
            return R0, 1.0, r
        R = fit_R_ClW(p_WQ=a, p_ClQ=b @ stretch_along(k=1.0 / k, r=r))
    return R, k, r


def servo_map(*, p_WQ, p_ClQ, R_ClW, min_spread) -> np.ndarray:
    """The map ``A_ClW`` that eq. (12) takes in place of ``R_ClW`` (the
    window's Kabsch fit): the window's depth stretch
    (``fit_depth_stretch``) where it is above 1, else ``R_ClW`` itself.

    Only a stretch is taken, and only along the ray: with the rotation
    alone the image Jacobian is then too small along the depth, which
    puts the loop's gain there ``k`` times too high (6545's arm overshot
    its way down onto the table), while a compressed depth only slows
    the loop. A general linear map (nine numbers from two seconds of
    motion) was tried and shears: on wide seed 1012 it sent a pushing
    arm up and the other down onto the table.
    """
    R, k, r = fit_depth_stretch(
        p_WQ=p_WQ, p_ClQ=p_ClQ, min_spread=min_spread, R_ClW=R_ClW
    )
    if not k > 1.0:
        return np.asarray(R_ClW, dtype=float)
    return stretch_along(k=k, r=r) @ R


def fit_residual_rms(*, p_WQ, p_ClQ, R_ClW):
    """RMS [m] of the centred residual (B_i - C_B) - R_ClW (A_i - C_A)
    (``R_ClW`` any 3x3 map: the rotation, or ``servo_map``'s)."""
    A, B = _as_point_sets(p_WQ, p_ClQ)
    r = (B - B.mean(axis=0)) - (A - A.mean(axis=0)) @ np.asarray(R_ClW).T
    return float(np.sqrt(np.mean(np.sum(r**2, axis=1))))


def point_spread(*, p):
    """RMS spread [m] of points along their second principal axis.

    Zero for collinear (or coincident) points; for points spread over a
    square of side s it is about s / sqrt(12).
    """
    p = np.asarray(p, dtype=float).reshape(-1, 3)
    if p.shape[0] < 2:
        return 0.0
    s = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    return float(s[1] / np.sqrt(p.shape[0]))


def estimate_R_ClW(*, p_WQ, p_ClQ, min_spread, min_pairs=3):
    """Fits R_ClW (and the servo's map ``A_ClW``, ``servo_map``), or
    returns None if the data are degenerate.

    Degenerate: fewer than max(3, min_pairs) pairs, or either point set has
    a second-principal-axis spread (``point_spread``) below min_spread [m].

    Returns:
        A RotationEstimate, or None.
    """
    A, B = _as_point_sets(p_WQ, p_ClQ)
    if A.shape[0] < max(3, min_pairs):
        return None
    if min(point_spread(p=A), point_spread(p=B)) < min_spread:
        return None
    R_ClW = fit_R_ClW(p_WQ=A, p_ClQ=B)
    rms = fit_residual_rms(p_WQ=A, p_ClQ=B, R_ClW=R_ClW)
    A_ClW = servo_map(p_WQ=A, p_ClQ=B, R_ClW=R_ClW, min_spread=min_spread)
    return RotationEstimate(
        R_ClW=R_ClW,
        residual_rms=rms,
        A_ClW=A_ClW,
        map_residual_rms=fit_residual_rms(p_WQ=A, p_ClQ=B, R_ClW=A_ClW),
    )


def spans_two_poses(
    *, estimate, p_ClQ, max_residual, max_relative_residual
) -> bool:
    """Whether the fit ``estimate`` (a ``RotationEstimate``) of a window
    whose camera-frame points are ``p_ClQ`` (N, 3) says the window holds
    pairs from two head poses: its residual (``map_residual_rms``, m)
    above ``max_residual``, or above ``max_relative_residual`` times the
    RMS of the window's ways (the points about their centroid).

    The relative test is for small windows. Wide seed 1009's, 3 cm
    across, was held through a 1.4 s loss of the view while the head
    moved 6 deg and 4 cm: its fits left 15-19 mm, under 2 cm but 44-62 %
    of its ways, turned the estimate by 5-8 deg a frame, and the arm's
    servo drove its marker out of the image. Consistent windows left at
    most 23 % (the seeded default, wide seeds 1002 and 1011).
    """
    residual = estimate.map_residual_rms
    ways = np.asarray(p_ClQ, float) - np.mean(p_ClQ, axis=0)
    ways_rms = float(np.sqrt(np.mean(np.sum(ways**2, axis=1))))
    return bool(
        residual > max_residual or residual > max_relative_residual * ways_rms
    )


@dc.dataclass(frozen=True)
class RotationEstimatorParams:
    """The sliding window of the online R_ClW estimate (P2 eq. 15), as
    ``stereo_visual_space_system.StereoVisualSpace`` takes them (see
    there); the defaults are its own (the park controller's)."""

    min_spread: float = 0.01
    min_pairs: int = 20
    min_separation: float = 0.0
    max_residual: float = 0.02
    max_relative_residual: float = 0.35
    keep_on_reset: int = 3


class SlidingWindowRotationEstimator:
    """R_ClW from the last ``window_length`` pairs, P2 eq. (15).

    Old pairs leave the window as new ones arrive, so a camera that is moved
    during the task (P2 Fig. 6h) is re-estimated once the window holds only
    pairs seen from the new pose. When the window is degenerate (too few or
    near-collinear points), ``estimate`` keeps the previous estimate.

    Args:
        window_length: number of pairs kept.
        min_spread: minimum second-principal-axis RMS spread [m] of the
            window's points (see ``point_spread``).
        min_pairs: minimum number of pairs for a fit (at least 3).
        min_separation: a new pair is ignored if its p_W is closer than this
            [m] to the last stored one (keeps a still robot from flooding
            the window with copies of one point); 0 disables.
        initial_R_ClW: estimate returned before the first fit (identity if
            None), e.g. a rough guess of the camera orientation.
    """

    def __init__(
        self,
        *,
        window_length=50,
        min_spread=0.02,
        min_pairs=10,
        min_separation=0.0,
        initial_R_ClW=None,
    ):
        if window_length < 3:
            raise ValueError("window_length must be at least 3")
        self._window_length = int(window_length)
        self._min_spread = float(min_spread)
        self._min_pairs = int(min_pairs)
        self._min_separation = float(min_separation)
        self._pairs = collections.deque(maxlen=self._window_length)
        R0 = np.eye(3) if initial_R_ClW is None else np.asarray(initial_R_ClW)
        self._estimate = RotationEstimate(
            R_ClW=np.array(R0, dtype=float), residual_rms=float("inf")
        )
        self._fresh = False

    @property
    def window_length(self):
        return self._window_length

    @property
    def num_pairs(self):
        """Number of pairs currently in the window."""
        return len(self._pairs)

    @property
    def fresh(self):
        """True if the last ``estimate()`` call made a new fit."""
        return self._fresh

    def add(self, *, p_W, p_Cl):
        """Adds one pair (p_WT, p_ClT); returns False if it was ignored."""
        p_W = np.array(p_W, dtype=float).reshape(3)
        p_Cl = np.array(p_Cl, dtype=float).reshape(3)
        if not (np.all(np.isfinite(p_W)) and np.all(np.isfinite(p_Cl))):
            return False
        if self._pairs and self._min_separation > 0.0:
            if np.linalg.norm(p_W - self._pairs[-1][0]) < self._min_separation:
                return False
        self._pairs.append((p_W, p_Cl))
        return True

    def window(self):
        """The window as (p_W, p_Cl), two (n, 3) arrays, oldest first."""
        if not self._pairs:
            return np.zeros((0, 3)), np.zeros((0, 3))
        p_W, p_Cl = zip(*self._pairs, strict=True)
        return np.array(p_W), np.array(p_Cl)

    def clear(self):
        """Drops all pairs (keeps the current estimate)."""
        self._pairs.clear()

    def estimate(self):
        """Returns the current RotationEstimate (R_ClW, residual_rms).

        Refits from the window if it is not degenerate; otherwise returns
        the previous estimate (``fresh`` is then False).
        """
        p_W, p_Cl = self.window()
        result = estimate_R_ClW(
            p_WQ=p_W,
            p_ClQ=p_Cl,
            min_spread=self._min_spread,
            min_pairs=self._min_pairs,
        )
        self._fresh = result is not None
        if result is not None:
            self._estimate = result
        return self._estimate
