"""The kinematic ceiling of a setup: what ideal pushers could do with the
supervisor's planner, turns and re-plans included (issue 14).

``ideal_episode`` runs the planner (``park.planner.plan``) on the true
left camera's image of the box, move after move, and carries each move
out ideally: a turn turns the box in place by exactly the planned angle,
a push moves it as the planner's own rollout of P1's law predicts
(``pushing.push_prediction``, pushers that impose the motion). The reach
test is exact (the true arms' bases and the tool-down inverse
kinematics' reach, ``fair_setup.REACH_IK``). Nothing here is seen by the
controller: this is the bench asking whether a drawn task is within the
planner's repertoire at all, so that a campaign can count the episodes
that even ideal pushers cannot park apart from those the loop fails.

What it leaves out, on purpose: contact dynamics, the image noise, the
nominal models' errors, the arms' links (a move the links cannot make
is not caught here), time (``max_time``) and the faults (head moves,
zooms, occlusions): the ceiling is of the task, not of the episode.
"""

import dataclasses as dc
import math

import numpy as np

from push_servo.park.approach import next_move
from push_servo.park.fair_setup import HOME_MARKERS, footprint
from push_servo.park.phases import polar_gains
from push_servo.park.planner import Refused
from push_servo.perception.projection import project_points
from push_servo.pushing.box_rotation import turned_corners
from push_servo.pushing.polar_state import (
    canonical_corners,
    object_homography,
)
from push_servo.pushing.push_prediction import (
    corners_at,
    predict_push,
    predicted_error,
)
from push_servo.scene.scenario import Scenario
from push_servo.scene.stereo_head import (
    camera_configs,
    intrinsic_matrix,
    stereo_camera_poses,
)

REACH_IK = 0.82
"""The true arm's farthest fingertip point from its base axis,
horizontally (m): where the tool-down inverse kinematics stops solving
(``fair_setup.REACH``'s note)."""
MAX_MOVES = 10
"""Moves (turns and pushes) before the ideal episode gives up."""
POSITION_TOL, YAW_TOL_DEG = 0.01, 2.0
"""Parked, as the campaign scores it (``park.campaign.parked``)."""


@dc.dataclass(frozen=True)
class IdealEpisode:
    """The outcome of ``ideal_episode``: whether the box ends parked,
    after how many ``moves`` (of which ``turns``), the final errors
    (m, deg) and, when it is not parked, ``reason`` and its ``kind``
    without the move count: "refused", "no progress" or "too many
    moves"."""

    parked: bool
    moves: int
    turns: int
    position_error: float
    yaw_error_deg: float
    reason: str = ""
    kind: str = ""


class _Camera:
    """The true left camera at t = 0 and the box-top plane z = ``top``."""

    def __init__(self, *, scenario: Scenario):
        X_WL, _ = stereo_camera_poses(config=scenario.stereo_head)
        left, _ = camera_configs(config=scenario.stereo_head)
        self.K = intrinsic_matrix(camera=left)
        self.X_WC = X_WL
        self.top = float(scenario.box.size[2])

    def project(self, p_W) -> np.ndarray:
        uv, _ = project_points(K=self.K, X_WC=self.X_WC, p_W=p_W)
        return uv

    def lift(self, uv) -> np.ndarray:
        """(N, 2) table-plane xy of the pixels' points on the top."""
        R = self.X_WC.rotation().matrix()
        t = self.X_WC.translation()
        uv = np.atleast_2d(np.asarray(uv, float))
        rays = (R @ np.linalg.solve(self.K, np.c_[uv, np.ones(len(uv))].T)).T
        s = (self.top - t[2]) / rays[:, 2]
        return (t + s[:, None] * rays)[:, :2]


def top_corners_W(*, size, pose) -> np.ndarray:
    """(4, 3) the box top's corners at ``pose`` = (x, y, yaw_deg), in the
    object-fixed order of ``canonical_corners``."""
    return np.c_[footprint(size=size[:2], pose=pose), np.full(4, size[2])]


def pose_of(*, xy, size) -> np.ndarray:
    """(x, y, yaw_deg) of the box whose top's corners (object-fixed
    order) lie at ``xy`` (4, 2) (the least-squares rigid fit)."""
    q = canonical_corners(size=size[:2])
    centre = xy.mean(axis=0)
    M = (xy - centre).T @ q
    yaw = math.atan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1])
    return np.array([centre[0], centre[1], math.degrees(yaw)])


def _errors(pose, goal) -> tuple[float, float]:
    position = float(np.hypot(pose[0] - goal[0], pose[1] - goal[1]))
    yaw = (pose[2] - goal[2] + 180.0) % 360.0 - 180.0
    return position, float(yaw)


def ideal_episode(
    *,
    scenario: Scenario,
    max_moves: int = MAX_MOVES,
    reach: float | None = REACH_IK,
) -> IdealEpisode:
    """The planner's moves carried out ideally from the start (module
    note), until the box is parked, the planner refuses, a push leaves
    the box no nearer the goal, or ``max_moves`` moves. ``reach``: the
    arms' horizontal reach (m) that every contact must be within; None:
    pushers that reach anywhere."""
    box, config = scenario.box, scenario.park
    size = tuple(box.size[:2])
    camera = _Camera(scenario=scenario)
    bases = np.array([a.base_xy_yaw[:2] for a in scenario.arms], float)
    p_arms = camera.project(HOME_MARKERS)
    target = camera.project(top_corners_W(size=box.size, pose=box.goal))

    def within_reach(arm, uv) -> bool:
        xy = camera.lift(uv)
        return bool(np.all(np.hypot(*(xy - bases[arm]).T) <= reach))

    gains = polar_gains(config)
    pose = np.asarray(box.start, float)
    moves = turns = turns_in_a_row = 0
    turned = False

    def result(kind="", reason=""):
        position, yaw = _errors(pose, box.goal)
        parked = position < POSITION_TOL and abs(yaw) < YAW_TOL_DEG
        return IdealEpisode(
            parked=parked,
            moves=moves,
            turns=turns,
            position_error=position,
            yaw_error_deg=yaw,
            reason="" if parked else reason,
            kind="" if parked else kind,
        )

    while moves < max_moves:
        if result().parked:
            return result()
        corners = camera.project(top_corners_W(size=box.size, pose=pose))
        inputs = dict(
            corners=corners,
            H_IO=object_homography(corners=corners, size=size),
            target_corners=target,
            p_arms=p_arms,
            size=size,
            gains=gains,
            config=config,
            within_reach=None if reach is None else within_reach,
        )
        move = next_move(
            inputs=inputs, turned=turned, turns_in_a_row=turns_in_a_row
        )
        if isinstance(move, Refused):
            reason = f"refused after {moves} moves: {move.reason}"
            return result("refused", reason)
        moves += 1
        H_IO = inputs["H_IO"]
        if move.turn is not None:
            angle = move.turn.sense * move.turn.angle
            uv = turned_corners(H_IO=H_IO, size=size, angle=angle)
            pose = pose_of(xy=camera.lift(uv), size=box.size)
            turns += 1
            turns_in_a_row += 1
            turned = True
            continue
        before = _errors(pose, box.goal)
        final = _final_pose(move=move, inputs=inputs, config=config)
        uv = corners_at(H_IO=H_IO, size=size, pose=final)
        pose = pose_of(xy=camera.lift(uv), size=box.size)
        turned, turns_in_a_row = False, 0
        after = _errors(pose, box.goal)
        if _cost(after) >= _cost(before) - 1e-4:
            reason = f"a push made no progress (move {moves})"
            return result("no progress", reason)
    return result("too many moves", f"not parked in {max_moves} moves")


def ideal_report(*, scenario: Scenario) -> dict:
    """``ideal_episode`` as a campaign report's ``ideal`` entry."""
    return dc.asdict(ideal_episode(scenario=scenario))


def _cost(errors) -> float:
    position, yaw = errors
    return predicted_error(position_error=position, yaw_error_deg=yaw)


def _final_pose(*, move, inputs, config) -> np.ndarray:
    """Where the push's rollout ends (object frame of the push's start):
    the planner's own (``Move.final_pose``), or rolled out here for a
    push the planner did not roll out."""
    if move.final_pose is not None:
        return move.final_pose
    prediction = predict_push(
        corners=inputs["corners"],
        target_corners=inputs["target_corners"],
        size=inputs["size"],
        y_obj=move.push.y_obj,
        pushing_obj=move.push.p_obj,
        gains=inputs["gains"],
        lever=config.omega_lever,
        reference=config.reference,
        turn_efficiency=config.turn_efficiency,
    )
    return prediction.final_pose
