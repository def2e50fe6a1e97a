"""The stereo head moves on schedule, and the cameras move with it."""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from push_servo.images import rgb_array
from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import HeadMove, Scenario
from push_servo.scene.stereo_head_mount import head_pose_schedule, pose_at


def test_schedule_composes_moves_in_time_order():
    X0 = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [1, 2, 3])
    moves = [
        HeadMove(time=7, rotation_deg=[0, 0, -5], translation=[0, 0.02, 0]),
        HeadMove(time=4, rotation_deg=[8, 0, 0], translation=[0.03, 0, 0]),
    ]
    schedule = head_pose_schedule(X_WH0=X0, moves=moves)
    assert [t for t, _ in schedule] == [0, 4, 7]
    X4 = pose_at(schedule=schedule, t=5.0)
    expected_R4 = (
        X0.rotation() @ RollPitchYaw(np.deg2rad([8, 0, 0])).ToRotationMatrix()
    )
    np.testing.assert_allclose(X4.rotation().matrix(), expected_R4.matrix())
    np.testing.assert_allclose(X4.translation(), [1.03, 2, 3])
    X7 = pose_at(schedule=schedule, t=7.0)
    np.testing.assert_allclose(X7.translation(), [1.03, 2.02, 3])
    assert pose_at(schedule=schedule, t=3.999).IsExactlyEqualTo(X0)


def test_camera_image_changes_after_a_move():
    scenario = Scenario()
    scenario.stereo_head.moves = [HeadMove(time=1.0, rotation_deg=[0, 0, 8])]
    built = BuildSceneDiagram(scenario=scenario)
    diagram = built.diagram
    context = diagram.CreateDefaultContext()
    camera = diagram.GetSubsystemByName("left_camera")
    mount = diagram.GetSubsystemByName("stereo_head_mount")
    images, poses = [], []
    for t in (0.5, 1.5):
        context.SetTime(t)
        sub = camera.GetMyContextFromRoot(context)
        images.append(rgb_array(camera.color_image_output_port().Eval(sub)))
        X_WH = mount.GetOutputPort("X_WH").Eval(
            mount.GetMyContextFromRoot(context)
        )
        poses.append(RigidTransform(X_WH))  # Eval returns the cached value.
    angle = (
        poses[0].rotation().InvertAndCompose(poses[1].rotation()).ToAngleAxis()
    )
    assert np.isclose(np.rad2deg(angle.angle()), 8.0)
    changed = np.any(images[0] != images[1], axis=2).mean()
    assert changed > 0.1, f"only {changed:.1%} of the pixels changed"


def test_geometry_pose_follows_the_schedule():
    """The poses SceneGraph reads are the schedule's, before and after a
    move (one FramePoseVector per schedule entry)."""
    scenario = Scenario(cameras_enabled=False)
    scenario.stereo_head.moves = [HeadMove(time=1.0, rotation_deg=[0, 0, 8])]
    built = BuildSceneDiagram(scenario=scenario)
    context = built.diagram.CreateDefaultContext()
    mount = built.diagram.GetSubsystemByName("stereo_head_mount")
    sub = mount.GetMyContextFromRoot(context)
    for t in (0.0, 0.999, 1.0, 2.0):
        context.SetTime(t)
        X_WH = mount.GetOutputPort("X_WH").Eval(sub)
        poses = mount.GetOutputPort("geometry_pose").Eval(sub)
        assert poses.value(mount.frame_id).IsExactlyEqualTo(X_WH)
        expected = pose_at(schedule=mount._schedule, t=t)
        assert X_WH.IsExactlyEqualTo(expected)


def test_a_head_that_never_moves_is_posed_once(monkeypatch):
    """Without moves the poses depend on nothing: SceneGraph's reads at
    every plant step take the one computed value."""
    from pydrake.systems.analysis import Simulator

    from push_servo.scene.stereo_head_mount import StereoHeadMount

    calls = []
    calc = StereoHeadMount._calc_geometry_pose

    def counted(self, context, output):
        calls.append(context.get_time())
        calc(self, context, output)

    monkeypatch.setattr(StereoHeadMount, "_calc_geometry_pose", counted)
    built = BuildSceneDiagram(scenario=Scenario(cameras_enabled=False))
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(0.05)
    assert simulator.get_num_steps_taken() >= 40
    assert len(calls) == 1
    mount = built.diagram.GetSubsystemByName("stereo_head_mount")
    sub = mount.GetMyContextFromRoot(simulator.get_context())
    poses = mount.GetOutputPort("geometry_pose").Eval(sub)
    assert poses.value(mount.frame_id).IsExactlyEqualTo(mount._schedule[0][1])
