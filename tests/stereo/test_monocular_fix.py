"""The monocular fix (``monocular_fix``, ``StereoVisualSpace``): while one
image loses the marker, the tool point from the other image and the arm's
own motion since the last stereo fix."""

import numpy as np
import pytest
from stereo_test_helpers import rotation_about, world_to_camera

from push_servo.stereo.monocular_fix import nearest_on_ray, predicted_point
from push_servo.stereo.rig import project_points
from push_servo.stereo.stereo_visual_space_system import StereoVisualSpace
from push_servo.stereo.visual_space import choose_virtual_cameras

P_W0 = np.array([0.6, 0.1, 0.2])
MOVE_W = np.array([0.05, -0.08, -0.04])


@pytest.fixture
def cameras():
    return choose_virtual_cameras(
        p_V_min=[-0.6, -0.6, 0.8], p_V_max=[0.6, 0.6, 2.0], f_beta=600.0
    )


@pytest.mark.parametrize("side", ["left", "right"])
def test_nearest_on_ray_projects_to_the_pixel_and_is_nearest(true_rig, side):
    rng = np.random.default_rng(3)
    p_seen = np.array([0.1, -0.05, 1.3])
    uv = project_points(rig=true_rig, p_ClQ=p_seen)[0 if side == "left" else 1]
    p_guess = p_seen + rng.normal(scale=0.05, size=3)
    p = nearest_on_ray(rig=true_rig, side=side, uv=uv, p_ClQ=p_guess)
    # On the ray: it projects to uv in that camera.
    np.testing.assert_allclose(
        project_points(rig=true_rig, p_ClQ=p)[0 if side == "left" else 1],
        uv,
        atol=1e-9,
    )
    # Nearest: against a numeric search along the ray through p and p_seen.
    d = (p_seen - p) / np.linalg.norm(p_seen - p)
    s = np.linspace(-0.5, 0.5, 20001)
    distances = np.linalg.norm(p + s[:, None] * d - p_guess, axis=1)
    assert abs(s[np.argmin(distances)]) < 1e-4


def test_predicted_point_is_the_fix_moved_by_the_arm():
    R = rotation_about([0, 0, 1], 0.3)
    p = predicted_point(
        p_ClT0=[0, 0, 1], p_WT0=[1, 2, 3], p_WT=[1.1, 2, 3], R_ClW=R
    )
    np.testing.assert_allclose(p, [0, 0, 1] + R @ [0.1, 0, 0])


def _dut(rig, cameras, R_ClW, **kwargs):
    dut = StereoVisualSpace(
        rig=rig,
        cameras=cameras,
        initial_R_ClW=R_ClW,
        estimate_rotation=False,
        **kwargs,
    )
    return dut, dut.CreateDefaultContext()


def _frame(dut, context, *, rig, camera_pose, p_W, seen, t):
    """Fixes the pixels of the point p_W (true rig), which images see it
    and the arm's p_WT; runs the camera sample at t."""
    uv_l, uv_r = project_points(
        rig=rig, p_ClQ=world_to_camera(p_W, *camera_pose)
    )
    context.SetTime(t)
    dut.GetInputPort("left_pixel").FixValue(context, uv_l)
    dut.GetInputPort("right_pixel").FixValue(context, uv_r)
    dut.GetInputPort("left_pixel_valid").FixValue(context, [float(seen[0])])
    dut.GetInputPort("right_pixel_valid").FixValue(context, [float(seen[1])])
    dut.GetInputPort("p_WT").FixValue(context, p_W)
    update = dut.AllocateDiscreteVariables()
    dut.CalcForcedDiscreteVariableUpdate(context, update)
    context.SetDiscreteState(update)
    return uv_l, uv_r


@pytest.mark.parametrize("seen", [(True, False), (False, True)])
def test_one_image_and_the_arm_give_the_point(
    true_rig, cameras, camera_pose, seen
):
    """With the true rotation the monocular fix is the true point."""
    dut, context = _dut(true_rig, cameras, camera_pose[0])
    kw = dict(rig=true_rig, camera_pose=camera_pose)
    _frame(dut, context, p_W=P_W0, seen=(True, True), t=0.0, **kw)
    uv_l, _ = _frame(dut, context, p_W=P_W0 + MOVE_W, seen=seen, t=0.04, **kw)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0
    np.testing.assert_allclose(
        dut.GetOutputPort("p_ClT").Eval(context),
        world_to_camera(P_W0 + MOVE_W, *camera_pose),
        atol=1e-9,
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("left_pixel_estimate").Eval(context), uv_l, atol=1e-6
    )


def test_a_wrong_rotation_errs_along_the_ray_only(
    true_rig, cameras, camera_pose
):
    """A 10 deg error of R_ClW moves the monocular fix along the seen ray
    only: it still projects onto the left pixel, and the error is a
    fraction of the move."""
    R_wrong = rotation_about([0.3, 1, 0.2], np.radians(10.0)) @ camera_pose[0]
    dut, context = _dut(true_rig, cameras, R_wrong)
    kw = dict(rig=true_rig, camera_pose=camera_pose)
    _frame(dut, context, p_W=P_W0, seen=(True, True), t=0.0, **kw)
    uv_l, _ = _frame(
        dut, context, p_W=P_W0 + MOVE_W, seen=(True, False), t=0.04, **kw
    )
    p = dut.GetOutputPort("p_ClT").Eval(context)
    np.testing.assert_allclose(
        project_points(rig=true_rig, p_ClQ=p)[0], uv_l, atol=1e-6
    )
    error = np.linalg.norm(p - world_to_camera(P_W0 + MOVE_W, *camera_pose))
    assert 1e-4 < error < np.radians(10.0) * np.linalg.norm(MOVE_W)


def test_no_fix_without_a_stereo_one_or_beyond_max_travel(
    true_rig, cameras, camera_pose
):
    """One image gives the point only after a stereo fix and while the arm
    has moved less than max_monocular_travel since it, however long."""
    kw = dict(rig=true_rig, camera_pose=camera_pose)
    dut, context = _dut(
        true_rig, cameras, camera_pose[0], max_monocular_travel=0.1
    )
    # Never seen in both images: one image alone gives nothing.
    _frame(dut, context, p_W=P_W0, seen=(True, False), t=0.0, **kw)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0
    _frame(dut, context, p_W=P_W0, seen=(True, True), t=0.04, **kw)
    step = np.array([0.0, 0.0095, 0.0])  # 10 steps: 0.095 m.
    for k in range(1, 11):
        _frame(dut, context, p_W=P_W0 + k * step, seen=(False, True), t=k, **kw)
        assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0
    _frame(dut, context, p_W=P_W0 + 11 * step, seen=(False, True), t=11, **kw)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0
    # Neither image: nothing (max_blind_time 0).
    _frame(dut, context, p_W=P_W0, seen=(True, True), t=12.0, **kw)
    _frame(dut, context, p_W=P_W0, seen=(False, False), t=12.04, **kw)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0


def test_the_blind_fix_counts_from_the_last_sight_in_either_image(
    true_rig, cameras, camera_pose
):
    """A marker followed in one image for longer than max_blind_time is
    still predicted for max_blind_time once neither image sees it."""
    kw = dict(rig=true_rig, camera_pose=camera_pose)
    dut, context = _dut(true_rig, cameras, camera_pose[0], max_blind_time=1)
    _frame(dut, context, p_W=P_W0, seen=(True, True), t=0.0, **kw)
    _frame(dut, context, p_W=P_W0 + MOVE_W, seen=(True, False), t=3.0, **kw)
    _frame(dut, context, p_W=P_W0 + MOVE_W, seen=(False, False), t=3.96, **kw)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0
    assert dut.GetOutputPort("seen").Eval(context)[0] == 0.0
    np.testing.assert_allclose(
        dut.GetOutputPort("p_ClT").Eval(context),
        world_to_camera(P_W0 + MOVE_W, *camera_pose),
        atol=1e-9,
    )
    _frame(dut, context, p_W=P_W0 + MOVE_W, seen=(False, False), t=4.04, **kw)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0


def test_neither_image_predicts_the_point_for_max_blind_time(
    true_rig, cameras, camera_pose
):
    """The blind fix: with neither image, the point is the last stereo fix
    moved by the arm's own motion (true rotation: the true point), for
    max_blind_time since then; ``seen`` tells it apart."""
    kw = dict(rig=true_rig, camera_pose=camera_pose)
    dut, context = _dut(true_rig, cameras, camera_pose[0], max_blind_time=1)
    _frame(dut, context, p_W=P_W0, seen=(True, True), t=0.0, **kw)
    assert dut.GetOutputPort("seen").Eval(context)[0] == 1.0
    _frame(dut, context, p_W=P_W0 + MOVE_W, seen=(False, False), t=0.96, **kw)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0
    assert dut.GetOutputPort("seen").Eval(context)[0] == 0.0
    np.testing.assert_allclose(
        dut.GetOutputPort("p_ClT").Eval(context),
        world_to_camera(P_W0 + MOVE_W, *camera_pose),
        atol=1e-9,
    )
    _frame(dut, context, p_W=P_W0 + MOVE_W, seen=(False, False), t=1.04, **kw)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0
