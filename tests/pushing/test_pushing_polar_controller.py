"""The PolarController system against the plain functions."""

import math

import numpy as np
import pytest

from push_servo.pushing.camera_model import PinholeCamera, look_at_rotation
from push_servo.pushing.control_law import PolarGains, saturated_control
from push_servo.pushing.plan import PushPlan, no_plan
from push_servo.pushing.polar_controller import PolarController
from push_servo.pushing.polar_state import (
    apply_homography,
    canonical_corners,
    object_homography,
    polar_state_from_corners,
)
from push_servo.pushing.push_direction import choose_push_direction
from push_servo.pushing.pushing_points import object_to_image

SIZE = (0.40, 0.30)
GAINS = PolarGains(0.2, 1.4, 0.6)


def _corners(pose):
    p = np.array([0.55, -0.75, 1.25])
    cam = PinholeCamera(
        R_WC=look_at_rotation(p_WC=p, p_WT=[0.55, 0.05, 0]),
        p_WC=p,
        focal_px=550.0,
    )
    c, s = math.cos(pose[2]), math.sin(pose[2])
    pts = canonical_corners(size=SIZE) @ np.array([[c, -s], [s, c]]).T
    return apply_homography(H=cam.plane_homography(), p=pts + pose[:2])


TARGET = _corners(np.array([0.6, 0.0, 0.0]))
START = _corners(np.array([0.4, 0.3, 0.6]))


def _plan(corners, target=TARGET):
    """The planner's push for ``corners`` (P1 sec. 4-5)."""
    return choose_push_direction(
        corners=corners, target_corners=target, gains=GAINS, size=SIZE, mu=0.5
    )


def _dut(*, plan, corners=START, valid=True):
    """A PolarController with its inputs fixed: the plan (a PushPlan, a
    plan vector, or the choice of ``choose_push_direction``)."""
    dut = PolarController(gains=GAINS, box_size=SIZE)
    context = dut.CreateDefaultContext()
    if hasattr(plan, "pushing"):
        plan = PushPlan(
            y_obj=plan.y_obj,
            p_obj=np.stack([plan.pushing.p_left, plan.pushing.p_right]),
        )
    if isinstance(plan, PushPlan):
        plan = plan.to_vector()
    dut.GetInputPort("box_corners").FixValue(context, corners.ravel())
    dut.GetInputPort("box_valid").FixValue(context, [1.0 if valid else 0.0])
    dut.GetInputPort("plan").FixValue(context, plan)
    dut.GetInputPort("target_corners").FixValue(context, TARGET.ravel())
    return dut, context


def _expected(corners, plan):
    x_bar = polar_state_from_corners(
        corners=corners, target_corners=TARGET, y_obj=plan.y_obj, size=SIZE
    )
    H = object_homography(corners=corners, size=SIZE)
    pts = object_to_image(
        H_IO=H, p=np.stack([plan.pushing.p_left, plan.pushing.p_right])
    )
    G = apply_homography(H=H, p=np.zeros(2))
    r = np.linalg.norm(pts - G, axis=1)
    cmd = saturated_control(x_bar=x_bar, gains=GAINS, r_left=r[0], r_right=r[1])
    return x_bar, np.array([cmd.v, cmd.omega]), pts.ravel()


def test_outputs_match_plain_functions():
    plan = _plan(START)
    dut, context = _dut(plan=plan)
    assert dut.get_name() == "polar_controller"
    x_bar, vel, pts = _expected(START, plan)
    np.testing.assert_allclose(
        dut.GetOutputPort("polar_state").Eval(context), x_bar, atol=1e-12
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("object_velocity").Eval(context), vel, atol=1e-12
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("pushing_points").Eval(context), pts, atol=1e-9
    )
    frame = dut.GetOutputPort("object_frame").Eval(context)
    assert np.linalg.norm(frame[2:4]) == pytest.approx(1.0)
    assert dut.GetOutputPort("object_velocity").Eval(context)[0] > 0


def test_the_plan_moves_with_the_box():
    """The plan is object-fixed: a new sample is evaluated with the same
    direction, not a new one."""
    plan = _plan(START)
    moved = _corners(np.array([0.5, 0.1, 0.2]))
    dut, context = _dut(plan=plan, corners=moved)
    x_expected = polar_state_from_corners(
        corners=moved, target_corners=TARGET, y_obj=plan.y_obj, size=SIZE
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("polar_state").Eval(context), x_expected, atol=1e-12
    )


def test_no_plan_holds_still():
    dut, context = _dut(plan=no_plan())
    np.testing.assert_array_equal(
        dut.GetOutputPort("object_velocity").Eval(context), [0.0, 0.0]
    )
    assert np.isnan(dut.GetOutputPort("polar_state").Eval(context)).all()


def test_invalid_corners_hold_still_and_fixed_direction():
    plan = PushPlan(y_obj=np.array([0.0, -1.0]), p_obj=np.full((2, 2), np.nan))
    dut, context = _dut(plan=plan, valid=False)
    np.testing.assert_array_equal(
        dut.GetOutputPort("object_velocity").Eval(context), [0.0, 0.0]
    )
    assert np.isnan(dut.GetOutputPort("polar_state").Eval(context)).all()
    dut.GetInputPort("box_valid").FixValue(context, [1.0])
    x = dut.GetOutputPort("polar_state").Eval(context)
    ref = polar_state_from_corners(
        corners=START, target_corners=TARGET, y_obj=[0.0, -1.0], size=SIZE
    )
    np.testing.assert_allclose(x, ref, atol=1e-12)


def test_pusher_allocation_matches_plain_functions():
    from push_servo.pushing.allocation import allocate
    from push_servo.pushing.pusher_allocation import PusherAllocation

    ctrl, c_ctx = _dut(plan=_plan(START))
    vel = ctrl.GetOutputPort("object_velocity").Eval(c_ctx)
    frame = ctrl.GetOutputPort("object_frame").Eval(c_ctx)
    pts = ctrl.GetOutputPort("pushing_points").Eval(c_ctx)

    dut = PusherAllocation(k_e=2.0)
    context = dut.CreateDefaultContext()
    tool_l, tool_r = pts[:2] + [3.0, -1.0], pts[2:] + [-2.0, 0.5]
    for name, value in (
        ("object_velocity", vel),
        ("object_frame", frame),
        ("pushing_points", pts),
        ("tool_left", tool_l),
        ("tool_right", tool_r),
    ):
        dut.GetInputPort(name).FixValue(context, value)
    ref = allocate(
        v=vel[0],
        omega=vel[1],
        G=frame[:2],
        y_axis=frame[2:4],
        x_axis=frame[4:],
        p_left=pts[:2],
        p_right=pts[2:],
        tool_left=tool_l,
        tool_right=tool_r,
        k_e=2.0,
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("tool_velocity_left").Eval(context), ref.v_tool_left
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("tool_velocity_right").Eval(context), ref.v_tool_right
    )
    dut.GetInputPort("pushing_points").FixValue(context, np.full(4, np.nan))
    np.testing.assert_array_equal(
        dut.GetOutputPort("tool_velocity_left").Eval(context), [0.0, 0.0]
    )


def test_law_evaluated_once_per_input_change(monkeypatch):
    """The four outputs share one evaluation of the law, and a new input
    gives a new one."""
    plan = _plan(START)
    dut, context = _dut(plan=plan)
    calls = []
    evaluate = dut._evaluate
    monkeypatch.setattr(
        dut, "_evaluate", lambda c: calls.append(1) or evaluate(c)
    )
    names = ("polar_state", "object_velocity", "pushing_points")
    first = {n: dut.GetOutputPort(n).Eval(context) for n in names}
    dut.GetOutputPort("object_frame").Eval(context)
    assert len(calls) == 1
    moved = _corners(np.array([0.5, 0.1, 0.2]))
    dut.GetInputPort("box_corners").FixValue(context, moved.ravel())
    x_moved = dut.GetOutputPort("polar_state").Eval(context)
    dut.GetOutputPort("pushing_points").Eval(context)
    assert len(calls) == 2
    assert not np.allclose(x_moved, first["polar_state"])
    np.testing.assert_allclose(
        x_moved,
        polar_state_from_corners(
            corners=moved, target_corners=TARGET, y_obj=plan.y_obj, size=SIZE
        ),
        atol=1e-12,
    )
