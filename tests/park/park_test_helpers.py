"""Synthetic frames for the supervisor's phase tests, without a diagram.

A ``Bench`` projects the box's top corners and the two tool markers
through the default scenario's true stereo head (ground truth, test-side
only) and evaluates ``PolarController`` on the projected corners, so that
the frames are those the diagram would give for a box standing still.
"""

import dataclasses as dc
import math

import numpy as np

from push_servo.park.controller import marker_above_fingertip
from push_servo.park.frame import Frame
from push_servo.park.motion import desired_point
from push_servo.park.phases import (
    Phase,
    Setup,
    SupervisorModels,
    initial_state,
    polar_gains,
)
from push_servo.park.planner import plan
from push_servo.park.steps import advance
from push_servo.pushing.polar_controller import PolarController
from push_servo.pushing.polar_state import canonical_corners, object_homography
from push_servo.scene.builder import MakeArmControlPlant
from push_servo.scene.scenario import ParkConfig, Scenario
from push_servo.scene.stereo_head import stereo_camera_poses
from push_servo.stereo.nominal_model import true_rig, virtual_cameras
from push_servo.stereo.rig import project_points

ARMS = ("iiwa_left", "iiwa_right")
# The markers at the arms' home, at the height of the box top (m, world).
HOME_MARKERS_W = np.array([[0.42, 0.32, 0.15], [0.42, -0.32, 0.15]])


def box_top_W(*, pose, size) -> np.ndarray:
    """The top face's corners ``(4, 3)`` (world) of a box at (x, y, yaw
    deg), in ``canonical_corners`` order."""
    c, s = math.cos(math.radians(pose[2])), math.sin(math.radians(pose[2]))
    xy = canonical_corners(size=size[:2]) @ np.array([[c, -s], [s, c]]).T
    xy = xy + np.asarray(pose[:2], float)
    return np.column_stack([xy, np.full(4, size[2])])


@dc.dataclass
class Bench:
    """The default scene's head and box, as pixels."""

    scenario: Scenario = dc.field(default_factory=Scenario)
    config: ParkConfig | None = None
    push_height: float = 0.0

    def __post_init__(self):
        head = self.scenario.stereo_head
        self.rig = true_rig(config=head)
        X_WCl, _ = stereo_camera_poses(config=head)
        self.X_WCl, self.X_ClW = X_WCl, X_WCl.inverse()
        self.size = tuple(self.scenario.box.size)
        target, _ = self.corners(pose=self.scenario.box.goal)
        self.models = SupervisorModels(
            rig=self.rig,
            cameras=virtual_cameras(rig=self.rig),
            target_corners=target,
            box_size=self.size[:2],
            marker_above_fingertip=marker_above_fingertip(
                plant=MakeArmControlPlant(arm_config=self.scenario.arms[0])
            ),
            push_height=self.push_height,
        )
        config = self.config or self.scenario.park
        self.setup = Setup(
            models=self.models,
            config=config,
            period=1.0 / self.scenario.stereo_head.camera.fps,
        )
        self.polar = PolarController(
            gains=polar_gains(config),
            box_size=self.size[:2],
            lever=config.omega_lever,
            reference=config.reference,
        )
        self.polar_context = self.polar.CreateDefaultContext()

    def to_Cl(self, p_W) -> np.ndarray:
        return (self.X_ClW @ np.asarray(p_W, float).T).T

    def tracked_markers_W(self, *, state, t) -> np.ndarray:
        """Where perfectly tracking arms put the markers at ``t``: on their
        desired points (the bench's nominal rig is the true one). The
        home markers before the first plan."""
        if not np.any(state.plane_n):
            return HOME_MARKERS_W
        points = [
            desired_point(state=state, arm=arm, t=t)[0] for arm in state.arms
        ]
        return (self.X_WCl @ np.array(points).T).T

    def corners(self, *, pose) -> tuple[np.ndarray, np.ndarray]:
        """The box top's corners in the left and right images."""
        return project_points(
            rig=self.rig,
            p_ClQ=self.to_Cl(box_top_W(pose=pose, size=self.size)),
        )

    def frame(
        self,
        *,
        t: float,
        pose,
        plan=None,
        markers_W=HOME_MARKERS_W,
        valid: bool = True,
        polar_state=None,
    ) -> Frame:
        """The frame at ``t`` of a box at ``pose`` (x, y, yaw deg). The
        polar outputs are ``PolarController``'s for ``plan`` (a plan
        vector; none before the first plan); ``polar_state`` overrides its
        ``polar_state`` (to script the push's progress)."""
        left, right = self.corners(pose=pose)
        uv_l, _ = project_points(rig=self.rig, p_ClQ=self.to_Cl(markers_W))
        polar = {
            "polar_state": np.full(3, np.nan),
            "object_velocity": np.zeros(2),
            "object_frame": np.full(6, np.nan),
        }
        if plan is not None:
            ctx = self.polar_context
            self.polar.GetInputPort("box_corners").FixValue(ctx, left.ravel())
            self.polar.GetInputPort("box_valid").FixValue(ctx, [1.0])
            self.polar.GetInputPort("plan").FixValue(ctx, plan)
            self.polar.GetInputPort("target_corners").FixValue(
                ctx, self.models.target_corners.ravel()
            )
            for name in polar:
                polar[name] = np.array(self.polar.GetOutputPort(name).Eval(ctx))
        if polar_state is not None:
            polar["polar_state"] = np.asarray(polar_state, float)
        return Frame(
            t=t,
            corners_left=left,
            corners_right=right,
            box_valid=(valid, valid),
            markers=uv_l,
            markers_valid=(valid, valid),
            p_ClT=self.to_Cl(markers_W),
            tool_velocity=np.zeros((2, 2)),
            box_size=self.size[:2],
            **polar,
        )


START = (0.52, 0.02, 93.0)  # the default scenario's start pose
# A frame's changes that hide the box in both images.
HIDDEN = dict(
    box_valid=(False, False),
    corners_left=np.full((4, 2), np.nan),
    corners_right=np.full((4, 2), np.nan),
)


def step_frame(bench, state, *, t, pose=START, polar_state=None, **frame_kw):
    """One update on the bench's frame at ``t`` (markers on their desired
    points), changed by ``frame_kw``."""
    frame = bench.frame(
        t=t,
        pose=pose,
        plan=state.plan if state.push_plan() else None,
        polar_state=polar_state,
        markers_W=bench.tracked_markers_W(state=state, t=t),
    )
    frame = dc.replace(frame, **frame_kw)
    return advance(frame, state, bench.setup)


def step_until(bench, state, done, *, t_max, pose=START, polar=None, **kw):
    """Steps at the camera rate until ``done(state)``; ``polar(state, t)``
    scripts the polar state in PUSH and RETREAT. Returns the state and the
    phases visited."""
    t = state.t_last
    visited = [state.phase]
    while not done(state) and t < t_max:
        t += bench.setup.period
        scripted = state.phase in (Phase.PUSH, Phase.RETREAT)
        x = polar(state, t) if polar and scripted else None
        state = step_frame(bench, state, t=t, pose=pose, polar_state=x, **kw)
        if state.phase != visited[-1]:
            visited.append(state.phase)
    return state, visited


def into_push(bench):
    """The state at the first frame of the default episode's PUSH."""
    state, _ = step_until(
        bench, initial_state(), lambda s: s.phase == Phase.PUSH, t_max=30.0
    )
    assert state.phase == Phase.PUSH
    return state


def moved_bench(*, turn_deg=6.0, shift=(0.0, 0.03, 0.0)) -> Bench:
    """The default bench with its head turned about the vertical and
    shifted (the same box, arms and target image)."""
    scenario = Scenario()
    head = scenario.stereo_head
    look = np.asarray(head.look_at, float) - head.position
    c, s = np.cos(np.radians(turn_deg)), np.sin(np.radians(turn_deg))
    look = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ look
    position = np.asarray(head.position, float) + shift
    scenario.stereo_head = dc.replace(
        head, position=position.tolist(), look_at=(position + look).tolist()
    )
    return Bench(scenario=scenario)


def camera_move_in_push(bench):
    """The default episode's first PUSH, then the next frame from the head
    of ``moved_bench`` (the markers where the arms track): (the state
    before, the moved bench, that frame)."""
    state = into_push(bench)
    moved = moved_bench()
    t = state.t_last + bench.setup.period
    markers = bench.tracked_markers_W(state=state, t=t)
    frame = moved.frame(t=t, pose=START, plan=state.plan, markers_W=markers)
    return state, moved, frame


def camera_move_in_above(bench, *, at):
    """The default episode's ABOVE at ``at`` s, then a frame from the head
    of ``moved_bench`` (fiducials carry the goal): (the state before, the
    moved bench, that frame, the state after it)."""
    state, _ = step_until(
        bench, initial_state(), lambda s: s.phase == Phase.ABOVE, t_max=5.0
    )
    state, _ = step_until(bench, state, lambda s: s.t_last > at, t_max=5.0)
    moved = moved_bench()
    t = state.t_last + bench.setup.period
    markers = bench.tracked_markers_W(state=state, t=t)
    frame = moved.frame(t=t, pose=START, markers_W=markers)
    after = advance(dc.replace(frame, transfer=np.eye(3)), state, moved.setup)
    return state, moved, frame, after


def plan_at(pose, *, may_turn=True, within_reach=None):
    """``planner.plan`` on a ``Bench``'s exact image of the box at
    ``pose`` (x, y, yaw deg): the move, ``H_IO`` and the goal's corners."""
    bench = Bench()
    size = bench.size[:2]
    corners, _ = bench.corners(pose=pose)
    H_IO = object_homography(corners=corners, size=size)
    move = plan(
        corners=corners,
        H_IO=H_IO,
        target_corners=bench.models.target_corners,
        p_arms=bench.frame(t=0.0, pose=pose).markers,
        size=size,
        gains=polar_gains(bench.setup.config),
        config=bench.setup.config,
        may_turn=may_turn,
        within_reach=within_reach,
    )
    return move, H_IO, bench.models.target_corners
