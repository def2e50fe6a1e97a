"""Tests for the StereoVisualSpace LeafSystem (P2 sec. II)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from stereo_test_helpers import (
    rotation_about,
    rotation_angle_deg,
    sample_box,
    world_to_camera,
)

from push_servo.stereo.rig import StereoRig, perturb_rig, project_points
from push_servo.stereo.stereo_visual_space_system import StereoVisualSpace
from push_servo.stereo.triangulation import triangulate_points
from push_servo.stereo.visual_space import (
    calc_J_img,
    choose_virtual_cameras,
    to_visual_frame,
    visual_position,
)

INPUTS = [
    "left_pixel",
    "right_pixel",
    "left_pixel_valid",
    "right_pixel_valid",
    "p_WT",
]
OUTPUTS = [
    "X_s",
    "p_ClT",
    "R_ClW",
    "J_img",
    "valid",
    "seen",
    "left_pixel_estimate",
]


@pytest.fixture
def cameras():
    return choose_virtual_cameras(
        p_V_min=[-0.6, -0.6, 0.8], p_V_max=[0.6, 0.6, 2.0], f_beta=600.0
    )


def make_dut(rig, cameras, **kwargs):
    dut = StereoVisualSpace(rig=rig, cameras=cameras, **kwargs)
    dut.set_name("stereo_visual_space")
    return dut


def fix_measurement(
    dut, context, *, true_rig, camera_pose, p_WT, noise=0.0, rng=None, valid=1.0
):
    p_ClT = world_to_camera(p_WT, *camera_pose)
    uv_l, uv_r = project_points(rig=true_rig, p_ClQ=p_ClT)
    if noise:
        uv_l = uv_l + rng.normal(scale=noise, size=2)
        uv_r = uv_r + rng.normal(scale=noise, size=2)
    dut.GetInputPort("left_pixel").FixValue(context, uv_l)
    dut.GetInputPort("right_pixel").FixValue(context, uv_r)
    set_seen(dut, context, valid, valid)
    dut.GetInputPort("p_WT").FixValue(context, p_WT)
    return uv_l, uv_r


def sample_at(dut, context, **kwargs):
    """One forced camera sample of ``fix_measurement(**kwargs)``."""
    fix_measurement(dut, context, **kwargs)
    return sample(dut, context)


def set_seen(dut, context, left, right):
    """Fixes whether each image sees the marker."""
    dut.GetInputPort("left_pixel_valid").FixValue(context, [left])
    dut.GetInputPort("right_pixel_valid").FixValue(context, [right])


def sample(dut, context):
    """One forced camera sample: xd <- update(context)."""
    update = dut.AllocateDiscreteVariables()
    dut.CalcForcedDiscreteVariableUpdate(context, update)
    context.SetDiscreteState(update)
    return update


def test_ports(true_rig, cameras):
    dut = make_dut(true_rig, cameras)
    n_in, n_out = len(INPUTS), len(OUTPUTS)
    assert [dut.get_input_port(i).get_name() for i in range(n_in)] == INPUTS
    assert [dut.get_output_port(i).get_name() for i in range(n_out)] == OUTPUTS
    sizes = [dut.get_output_port(i).size() for i in range(n_out)]
    assert sizes == [3, 3, 9, 9, 1, 1, 2]
    # p_WT only feeds the state (the rotation, the monocular fix): no
    # algebraic loop through it.
    p_WT = dut.GetInputPort("p_WT").get_index()
    for i in range(n_out):
        assert not dut.HasDirectFeedthrough(input_port=p_WT, output_port=i)
    assert not dut.HasDirectFeedthrough(
        input_port=0, output_port=dut.GetOutputPort("R_ClW").get_index()
    )
    assert dut.HasDirectFeedthrough(input_port=0, output_port=0)


def test_outputs_match_plain_functions(true_rig, cameras, camera_pose):
    rng = np.random.default_rng(0)
    nominal = perturb_rig(
        rig=true_rig, error=0.02, rng=rng, principal_point_error=0.003
    )
    R_guess = camera_pose[0] @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    dut = make_dut(nominal, cameras, initial_R_ClW=R_guess)
    context = dut.CreateDefaultContext()
    p_WT = np.array([0.6, 0.1, 0.2])
    uv_l, uv_r = fix_measurement(
        dut,
        context,
        true_rig=true_rig,
        camera_pose=camera_pose,
        p_WT=p_WT,
        noise=0.5,
        rng=rng,
    )
    p_ClT = triangulate_points(rig=nominal, uv_l=uv_l, uv_r=uv_r)
    p_VT = to_visual_frame(cameras=cameras, p_ClQ=p_ClT)
    np.testing.assert_allclose(
        dut.GetOutputPort("p_ClT").Eval(context), p_ClT, rtol=1e-12
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("X_s").Eval(context),
        visual_position(cameras=cameras, p_VQ=p_VT),
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("R_ClW").Eval(context), R_guess.reshape(9)
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("J_img").Eval(context).reshape(3, 3),
        calc_J_img(cameras=cameras, p_VQ=p_VT, R_ClW=R_guess),
        rtol=1e-12,
    )
    assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0
    # The nominal rig is off, so the point is off too, but not by much.
    p_true = world_to_camera(p_WT, *camera_pose)
    assert 1e-4 < np.linalg.norm(p_ClT - p_true) < 0.1
    # Lost feature: valid = 0 and zeros.
    set_seen(dut, context, 0.0, 0.0)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0
    for name in ("X_s", "p_ClT", "J_img"):
        assert not np.any(dut.GetOutputPort(name).Eval(context))
    # Valid pixels but zero disparity: not a point in front of the rig.
    set_seen(dut, context, 1.0, 1.0)
    dut.GetInputPort("right_pixel").FixValue(context, uv_l + [30.0, 0.0])
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0


def test_forced_updates_converge_to_the_true_rotation(
    true_rig, cameras, camera_pose, workspace_W
):
    rng = np.random.default_rng(1)
    R_ClW_true = camera_pose[0]
    window = 30
    dut = make_dut(true_rig, cameras, window_length=window, min_pairs=10)
    context = dut.CreateDefaultContext()
    errors, num_pairs = [], []
    for p_WT in sample_box(rng, *workspace_W, 2 * window):
        sample_at(
            dut,
            context,
            true_rig=true_rig,
            camera_pose=camera_pose,
            p_WT=p_WT,
            noise=0.3,
            rng=rng,
        )
        R = dut.GetOutputPort("R_ClW").Eval(context).reshape(3, 3)
        errors.append(rotation_angle_deg(R, R_ClW_true))
        num_pairs.append(dut.get_num_pairs(context))
    assert num_pairs[:3] == [1, 2, 3] and num_pairs[-1] == window
    # Identity until min_pairs pairs, then the fit.
    assert errors[0] == pytest.approx(rotation_angle_deg(np.eye(3), R_ClW_true))
    assert errors[0] > 30.0
    assert errors[10] < 5.0
    assert max(errors[window:]) < 1.0
    estimate = dut.get_rotation_estimate(context)
    assert estimate.residual_rms < 0.02
    np.testing.assert_allclose(
        estimate.R_ClW.reshape(9), dut.GetOutputPort("R_ClW").Eval(context)
    )
    # An invalid sample adds nothing.
    set_seen(dut, context, 0.0, 0.0)
    before = context.get_discrete_state().Clone()
    after = sample(dut, context)
    for i in range(before.num_groups()):
        np.testing.assert_array_equal(
            after.get_vector(i).get_value(), before.get_vector(i).get_value()
        )


def test_nominal_rig_error_gives_a_coarse_estimate(
    true_rig, cameras, camera_pose, workspace_W
):
    rng = np.random.default_rng(2)
    p_WT_samples = sample_box(rng, *workspace_W, 50)
    results = {}
    for error in (0.0, 0.01):
        nominal = perturb_rig(
            rig=true_rig,
            error=error,
            rng=rng,
            principal_point_error=0.3 * error,
        )
        dut = make_dut(nominal, cameras)
        context = dut.CreateDefaultContext()
        for p_WT in p_WT_samples:
            sample_at(
                dut,
                context,
                true_rig=true_rig,
                camera_pose=camera_pose,
                p_WT=p_WT,
                noise=0.3,
                rng=rng,
            )
        estimate = dut.get_rotation_estimate(context)
        results[error] = (
            rotation_angle_deg(estimate.R_ClW, camera_pose[0]),
            estimate.residual_rms,
        )
    assert results[0.0][0] < 1.0
    # A wrong rig distorts the triangulated points: a coarse rotation
    # (P2 Remark 2) and a larger fit residual that says so.
    assert results[0.01][0] < 10.0
    assert results[0.01][1] > results[0.0][1]


def test_periodic_update_in_a_simulator(true_rig, cameras, camera_pose):
    period = 1.0 / 25.0
    dut = make_dut(true_rig, cameras, period=period)
    context = dut.CreateDefaultContext()
    fix_measurement(
        dut,
        context,
        true_rig=true_rig,
        camera_pose=camera_pose,
        p_WT=np.array([0.6, 0.0, 0.2]),
    )
    simulator = Simulator(dut, context)
    simulator.AdvanceTo(5.5 * period)
    # Samples at t = 0, 1, ..., 5 periods.
    assert dut.get_num_pairs(context) == 6
    # One repeated point is degenerate: the estimate stays at the guess.
    np.testing.assert_allclose(
        dut.GetOutputPort("R_ClW").Eval(context), np.eye(3).reshape(9)
    )
    assert dut.get_rotation_estimate(context).residual_rms == np.inf


def test_triangulated_once_per_change_of_the_pixels(
    true_rig, cameras, camera_pose, monkeypatch
):
    """The four pixel outputs and the update share one triangulation; new
    pixels give a new one."""
    dut = make_dut(true_rig, cameras)
    context = dut.CreateDefaultContext()
    calls = []
    measure = dut._calc_measurement
    monkeypatch.setattr(
        dut, "_calc_measurement", lambda c: calls.append(1) or measure(c)
    )
    fix_measurement(
        dut, context, true_rig=true_rig, camera_pose=camera_pose,
        p_WT=np.array([0.5, 0.0, 0.1]),
    )  # fmt: skip
    for name in ("X_s", "p_ClT", "J_img", "valid"):
        dut.GetOutputPort(name).Eval(context)
    sample(dut, context)
    assert len(calls) == 1
    p_WT = np.array([0.4, 0.1, 0.2])
    fix_measurement(
        dut, context, true_rig=true_rig, camera_pose=camera_pose, p_WT=p_WT
    )
    p_ClT = dut.GetOutputPort("p_ClT").Eval(context)
    assert len(calls) == 2
    np.testing.assert_allclose(
        p_ClT, world_to_camera(p_WT, *camera_pose), atol=1e-9
    )


def test_image_jacobian_takes_the_nominal_rigs_stretch(
    true_rig, cameras, camera_pose
):
    """A nominal rig whose right principal point is 12 px off (a disparity
    error) and whose focal lengths are 5 % long stretches the
    reconstruction along the depth. After the arm has moved through a
    0.2 m window, the loop gain along the depth (the true derivative of
    the visual position with respect to the tool's world position, central
    differences through the true cameras and the nominal triangulation,
    times the inverse of ``J_img``) exceeds 1 by less than half as much
    with the window's map (``servo_map``) as with eq. (12)'s rotation
    alone."""
    K_l, K_r = true_rig.K_l.copy(), true_rig.K_r.copy()
    K_l[:2, :2] *= 1.05
    K_r[:2, :2] *= 1.05
    K_r[0, 2] -= 12.0
    nominal = StereoRig(
        K_l=K_l, K_r=K_r, R_ClCr=true_rig.R_ClCr, p_ClCr=true_rig.p_ClCr
    )
    rng = np.random.default_rng(11)
    centre = np.array([0.6, 0.0, 0.15])
    dut = make_dut(nominal, cameras, min_pairs=20, min_spread=0.01)
    context = dut.CreateDefaultContext()
    points = sample_box(rng, centre - 0.1, centre + 0.1, 50)
    for p_WT in [*points, centre]:
        sample_at(
            dut,
            context,
            true_rig=true_rig,
            camera_pose=camera_pose,
            p_WT=p_WT,
        )

    def X_s(p_W):
        uv_l, uv_r = project_points(
            rig=true_rig, p_ClQ=world_to_camera(p_W, *camera_pose)
        )
        p_Cl = triangulate_points(rig=nominal, uv_l=uv_l, uv_r=uv_r)
        p_V = to_visual_frame(cameras=cameras, p_ClQ=p_Cl)
        return visual_position(cameras=cameras, p_VQ=p_V)

    h = 1e-5
    J_fd = np.column_stack(
        [
            (X_s(centre + h * e) - X_s(centre - h * e)) / (2 * h)
            for e in np.eye(3)
        ]
    )
    J = dut.GetOutputPort("J_img").Eval(context).reshape(3, 3)
    p_V = to_visual_frame(
        cameras=cameras, p_ClQ=dut.GetOutputPort("p_ClT").Eval(context)
    )
    R = dut.GetOutputPort("R_ClW").Eval(context).reshape(3, 3)
    J_rotation = calc_J_img(cameras=cameras, p_VQ=p_V, R_ClW=R)

    def top_gain(J_model):
        return np.linalg.svd(J_fd @ np.linalg.inv(J_model), compute_uv=False)[0]

    # 1.56 with the rotation, 1.22 with the map: the excess more than
    # halved (the rest is the focal lengths' error across the depth).
    assert top_gain(J_rotation) > 1.4, top_gain(J_rotation)
    assert top_gain(J) - 1.0 < 0.5 * (top_gain(J_rotation) - 1.0)


def _small_loop(n, *, phase=0.0):
    """``n`` tool points on a 3 cm x 1.5 cm loop at one height (W): the
    small window a short move leaves."""
    a = phase + np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.stack(
        [0.6 + 0.03 * np.cos(a), 0.015 * np.sin(a), 0.15 + 0 * a], axis=1
    )


def _rotation_errors(*, dut, context, true_rig, camera_pose, points, rng):
    """Samples the marker at ``points`` (W) seen from ``camera_pose``
    (0.1 px of noise); after each, the estimate's error (deg) against that
    pose's rotation."""
    errors = []
    for p_WT in points:
        sample_at(
            dut,
            context,
            true_rig=true_rig,
            camera_pose=camera_pose,
            p_WT=p_WT,
            noise=0.1,
            rng=rng,
        )
        R = dut.GetOutputPort("R_ClW").Eval(context).reshape(3, 3)
        errors.append(rotation_angle_deg(R, camera_pose[0]))
    return errors


@pytest.mark.parametrize("relative", [0.35, np.inf])
def test_a_small_window_across_a_head_move_is_not_fitted(
    true_rig, cameras, camera_pose, relative
):
    # Wide seed 1009: a short path's window, the head moved (here 3 deg,
    # and 4 cm along its axis) while the view was hidden. The fit of the
    # mixed window leaves less than max_residual (2 cm) but most of its
    # ways: it must not replace the estimate (with the relative test off
    # it does, and turns the estimate far from either pose's rotation).
    rng = np.random.default_rng(5)
    R0, p0 = camera_pose
    dR = rotation_about([0.3, -0.2, 1.0], np.radians(3.0))
    moved = (dR @ R0, dR @ p0 + np.array([0.0, 0.0, 0.04]))
    dut = make_dut(
        true_rig,
        cameras,
        window_length=40,
        min_pairs=20,
        min_spread=0.005,
        max_relative_residual=relative,
    )
    context = dut.CreateDefaultContext()
    kw = dict(dut=dut, context=context, true_rig=true_rig, rng=rng)
    errors = _rotation_errors(
        points=_small_loop(30), camera_pose=camera_pose, **kw
    )
    assert errors[-1] < 3.0
    after = _rotation_errors(
        points=_small_loop(12, phase=0.2), camera_pose=moved, **kw
    )
    worst = max(after)
    residual = dut.get_rotation_estimate(context).residual_rms
    if np.isfinite(relative):
        # Kept (and refitted from the new pose's pairs only, once there
        # are enough of them): never farther off than the move itself.
        assert worst < 3.0 + 2.0
    else:
        assert worst > 15.0 and residual < 0.02
