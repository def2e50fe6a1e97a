"""AddVisualServo: the three systems of one arm's servo, named and wired,
with the configured rotation estimate."""

import dataclasses as dc

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from push_servo.control.nominal_arm import make_nominal_servo
from push_servo.control.visual_servo import AddVisualServo
from push_servo.scene.scenario import Scenario


def _servo(*, estimate_rotation=True, **kwargs):
    scenario = Scenario()
    scenario = dc.replace(
        scenario,
        controller=dc.replace(
            scenario.controller, estimate_rotation=estimate_rotation
        ),
    )
    nominal = make_nominal_servo(
        scenario=scenario, rng=np.random.default_rng(0)
    )
    builder = DiagramBuilder()
    arm = nominal.arms[0]
    dut = AddVisualServo(builder, arm=arm, nominal=nominal, **kwargs)
    return builder, nominal, arm, dut


def _connections(builder):
    return {
        (dst.get_name(), dst.get_input_port(i).get_name()): (
            src.get_name(),
            src.get_output_port(j).get_name(),
        )
        for (dst, i), (src, j) in builder.connection_map().items()
    }


def test_systems_are_named_and_wired():
    builder, _, arm, dut = _servo()
    n = arm.name
    assert dut.kinematics.get_name() == f"{n}_tool_point_kinematics"
    assert dut.stereo.get_name() == f"{n}_stereo_visual_space"
    assert dut.controller.get_name() == f"{n}_adaptive_controller"
    links = _connections(builder)
    stereo, controller = dut.stereo.get_name(), dut.controller.get_name()
    assert links[(stereo, "p_WT")] == (f"{n}_tool_point_kinematics", "p_BT")
    assert links[(controller, "X_s")] == (stereo, "X_s")
    assert links[(controller, "J_img")] == (stereo, "J_img")
    assert links[(controller, "X_s_valid")] == (f"{n}_servo_enable", "valid")
    assert dut.enable.get_system().get_name() == f"{n}_servo_enable"
    # What the caller connects is left open.
    for port in (
        *dut.pixel.values(),
        *dut.pixel_valid.values(),
        *dut.state,
        dut.X_sd,
        dut.Xdot_sd,
        dut.enable,
    ):
        key = (port.get_system().get_name(), port.get_name())
        assert key not in links


def test_without_enable_the_stereo_valid_gates_the_controller():
    builder, _, _, dut = _servo(with_enable=False)
    assert dut.enable is None
    links = _connections(builder)
    assert links[(dut.controller.get_name(), "X_s_valid")] == (
        dut.stereo.get_name(),
        "valid",
    )


@pytest.mark.parametrize("estimate_rotation", [True, False])
def test_rotation_update_follows_estimate_rotation(estimate_rotation):
    _, nominal, arm, dut = _servo(estimate_rotation=estimate_rotation)
    event = dut.stereo.GetUniquePeriodicDiscreteUpdateAttribute()
    # The samples run at the camera rate either way (the monocular fix
    # needs them); only the fit is switched.
    assert event.period_sec() == nominal.camera_period
    assert event.offset_sec() == nominal.camera_offset + 0.001
    stereo = dut.stereo
    context = stereo.CreateDefaultContext()
    for name in ("left_pixel_valid", "right_pixel_valid"):
        stereo.GetInputPort(name).FixValue(context, [1.0])
    for k in range(30):
        stereo.GetInputPort("left_pixel").FixValue(context, [300.0 + k, 240.0])
        stereo.GetInputPort("right_pixel").FixValue(context, [250.0 + k, 240])
        stereo.GetInputPort("p_WT").FixValue(context, [0.5 + 0.01 * k, 0, 0])
        update = stereo.AllocateDiscreteVariables()
        stereo.CalcForcedDiscreteVariableUpdate(context, update)
        context.SetDiscreteState(update)
    assert (stereo.get_num_pairs(context) > 0) == estimate_rotation
    context = dut.stereo.CreateDefaultContext()
    np.testing.assert_array_equal(
        dut.stereo.GetOutputPort("R_ClW").Eval(context),
        arm.R_ClB_guess.reshape(9),
    )
