"""Predicting a push before it is made: a rollout of P1's law.

P1 chooses the motion direction by the Lyapunov cost of the initial state
(sec. 4, eq. 55). The cost does not see the forward-only bound ``|omega| <=
v / r`` (eq. 43): with two pushers on one face the box's tightest turn has
the radius of their lever arm, so a large heading error close to the goal
can be unreachable along the cheapest direction and reachable along
another. ``predict_push`` runs the image-based law of this package (the
kinematic closed loop of ``kinematic``) from the current image, before
anything moves, and says whether it converges
(``rollout.simulate_rollout``).

No calibration is needed. The object coordinates of
``polar_state.object_homography`` are metric on the box's top plane (the
box's nominal size), so the homography ``H_0`` of the current corners maps
that plane, in the frame of the box as it is now, into the image: the
rollout moves a box of the nominal size on that plane and images it with
``H_0``. The goal pose in the same frame is ``H_0^-1 H_T`` applied to the
object frame, ``H_T`` being the target image's homography.

``choose_predicted_direction`` then takes, among the pushable (and
reachable) candidate directions of ``push_direction.choose_push_direction``,
the cheapest one whose rollout converges.
"""

import dataclasses
import math

import numpy as np

from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.polar_state import (
    apply_homography,
    canonical_corners,
    object_homography,
    wrap_angle,
)
from push_servo.pushing.push_direction import (
    PushDirection,
    pushing_for_direction,
)
from push_servo.pushing.rollout import simulate_rollout


@dataclasses.dataclass
class PushPrediction:
    """Result of ``predict_push`` (lengths in the object units, m)."""

    converges: bool
    position_error: float
    """Distance of the predicted final centre from the goal."""
    yaw_error_deg: float
    time: float
    """Predicted duration of the push (s)."""
    final_pose: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros(3)
    )
    """Predicted ``(x, y, yaw)`` at the end, in the frame of the box at the
    start (m, rad)."""


def goal_in_current_frame(*, corners, target_corners, size):
    """``(x, y, yaw)`` of the goal in the frame of the box as it is now."""
    H_0 = object_homography(corners=corners, size=size)
    H_T = object_homography(corners=target_corners, size=size)
    M = np.linalg.inv(H_0) @ H_T
    G, ahead = apply_homography(H=M, p=np.array([[0.0, 0.0], [0.01, 0.0]]))
    yaw = math.atan2(ahead[1] - G[1], ahead[0] - G[0])
    return np.array([G[0], G[1], yaw])


def corners_at(*, H_IO, size, pose):
    """Image corners of the box at ``pose`` = ``(x, y, yaw)`` (m, rad), a
    pose in the object frame of ``H_IO`` (``object_homography``)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    R = np.array([[c, -s], [s, c]])
    return apply_homography(
        H=H_IO, p=canonical_corners(size=size) @ R.T + np.asarray(pose[:2])
    )


def predict_push(
    *,
    corners,
    target_corners,
    size,
    y_obj,
    pushing_obj,
    gains: PolarGains,
    lever="lateral",
    reference="centre",
    duration=40.0,
    dt=0.08,
    position_tol=0.005,
    yaw_tol_deg=1.0,
    turn_efficiency=1.0,
) -> PushPrediction:
    """Rolls P1's closed loop out from the current image (see module note).

    Args:
        corners: ``(4, 2)`` current ordered corners (pixels).
        target_corners: ``(4, 2)`` corners in the target image.
        size: the box's nominal top-face size (m).
        y_obj: the motion direction in object coordinates.
        pushing_obj: ``(2, 2)`` ``P_L``, ``P_R`` in object coordinates.
        gains: P1 eq. (24)-(25) gains.
        lever: the eq. (44) distance (``control_law.pusher_levers``).
        reference: the unicycle's point (``control_law.reference_point``).
        duration, dt: the rollout's horizon and step (s).
        position_tol, yaw_tol_deg: what counts as converged.
        turn_efficiency: the share of the commanded turn the box makes
            (``rollout.simulate_rollout``).
    """
    corners = np.asarray(corners, float).reshape(4, 2)
    target_corners = np.asarray(target_corners, float).reshape(4, 2)
    size = tuple(float(s) for s in size)
    H_0 = object_homography(corners=corners, size=size)
    goal = goal_in_current_frame(
        corners=corners, target_corners=target_corners, size=size
    )

    def observe(pose):
        return corners_at(H_IO=H_0, size=size, pose=pose)

    # Ideal pushers that impose the motion (the "pushers" world-speed
    # model), the box of the nominal size, tools on the pushing points
    # (k_e = 0: no tracking error), stopped when the image errors vanish.
    rows = simulate_rollout(
        H_IW=H_0,
        observe=observe,
        pose=np.zeros(3),
        goal=goal,
        corners=corners,
        target_corners=target_corners,
        y_obj=np.asarray(y_obj, float),
        pushing_obj=np.asarray(pushing_obj, float),
        size_nom=list(size),
        to_true=np.ones(2),
        gains=gains,
        k_e=0.0,
        omega_lever=lever,
        omega_saturation=True,
        reference=reference,
        world_speed_model="pushers",
        speed_scale_m_per_px=0.001,
        dt=dt,
        duration=duration,
        stop_rho_px=0.005,
        stop_phi_deg=0.01,
        pusher_offset_px=0.0,
        turn_efficiency=turn_efficiency,
    )
    pose = rows[-1]["pose"]
    position = float(np.linalg.norm(pose[:2] - goal[:2]))
    yaw = math.degrees(float(wrap_angle(angle=pose[2] - goal[2])))
    return PushPrediction(
        converges=position < position_tol and abs(yaw) < yaw_tol_deg,
        position_error=position,
        yaw_error_deg=yaw,
        time=float(rows[-1]["t"]),
        final_pose=np.asarray(pose, float).copy(),
    )


@dataclasses.dataclass
class PredictedChoice:
    """Result of ``choose_predicted_direction``."""

    theta: float
    y_obj: np.ndarray
    pushing_obj: np.ndarray
    prediction: PushPrediction
    cheapest: bool
    """True if it is the direction of least eq. (55) cost."""
    tried: int


def predicted_error(*, position_error, yaw_error_deg) -> float:
    """How far a rollout ends from the goal, for ranking rollouts that do
    not converge: position error (m) plus 0.1 m per rad of yaw error."""
    return position_error + 0.1 * math.radians(abs(yaw_error_deg))


def _error_of(prediction) -> float:
    return predicted_error(
        position_error=prediction.position_error,
        yaw_error_deg=prediction.yaw_error_deg,
    )


def choose_predicted_direction(
    *,
    choice: PushDirection,
    corners,
    target_corners,
    size,
    mu,
    delta_gamma,
    max_lever,
    gains: PolarGains,
    lever="lateral",
    reference="centre",
    stride_deg=3.0,
    max_tries=40,
    turn_efficiency=1.0,
) -> PredictedChoice | None:
    """The cheapest feasible direction whose rollout converges.

    Candidates are ``choice``'s own direction, then its feasible sampled
    directions (``choice.feasible_mask``) at least ``stride_deg`` apart, in
    order of increasing eq. (55) cost. If none converges, the one with the
    smallest predicted error (position in m plus yaw in rad times 0.1 m) is
    returned with ``prediction.converges`` False. None if ``choice`` is
    infeasible.
    """
    if not choice.feasible:
        return None
    separation = math.radians(stride_deg)
    idx = np.flatnonzero(choice.feasible_mask)
    idx = idx[np.argsort(choice.candidate_cost[idx])]
    thetas = [choice.theta]
    for i in idx:
        th = float(choice.thetas[i])
        if all(
            abs(float(wrap_angle(angle=th - t))) >= separation for t in thetas
        ):
            thetas.append(th)
    best = None
    for k, th in enumerate(thetas[:max_tries]):
        ok, pts = pushing_for_direction(
            theta=th,
            size=size,
            mu=mu,
            delta_gamma=delta_gamma,
            max_lever=max_lever,
        )
        if not ok:
            continue
        y_obj = np.array([math.cos(th), math.sin(th)])
        p_obj = np.stack([pts.p_left, pts.p_right])
        pred = predict_push(
            corners=corners,
            target_corners=target_corners,
            size=size,
            y_obj=y_obj,
            pushing_obj=p_obj,
            gains=gains,
            lever=lever,
            reference=reference,
            turn_efficiency=turn_efficiency,
        )
        result = PredictedChoice(
            theta=th,
            y_obj=y_obj,
            pushing_obj=p_obj,
            prediction=pred,
            cheapest=k == 0,
            tried=k + 1,
        )
        if pred.converges:
            return result

        if best is None or _error_of(pred) < _error_of(best.prediction):
            best = result
    if best is not None:
        best.tried = min(len(thetas), max_tries)
    return best
