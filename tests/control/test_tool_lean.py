"""The tools lean away from each other (``nominal_arm.tool_axis``,
``control.tool_lean``).

Two fingertips on one face of a small box put the arms' forearms into each
other when both tools stand vertical. These tests check the axis the servo
is given and, on the scene's collision geometry, that the lean is what
keeps the arms apart.
"""

import math

import numpy as np
import pytest
from fingertip_ik import fingertip_ik

from push_servo.control.arm_clearance import CellArms
from push_servo.control.nominal_arm import (
    TOOL_LEAN_DEG,
    make_nominal_servo,
    tool_axis,
)
from push_servo.control.tool_lean import (
    FAR,
    NEAR,
    ToolLean,
    lean_factor,
    leaned_axis,
)
from push_servo.scene.builder import MakeArmControlPlant, X_WBase
from push_servo.scene.scenario import Scenario, load_scenario


def test_each_tool_leans_towards_the_other_arm():
    arms = Scenario().arms
    for arm, other in ((arms[0], arms[1]), (arms[1], arms[0])):
        dut = tool_axis(arm=arm, others=[other])
        assert np.linalg.norm(dut) == pytest.approx(1.0, abs=1e-12)
        down = math.degrees(math.acos(-dut[2]))
        assert down == pytest.approx(TOOL_LEAN_DEG, abs=1e-9)
        # The horizontal part points at the other arm's base.
        X_WB = X_WBase(xy_yaw=arm.base_xy_yaw)
        p_BO = X_WB.inverse() @ X_WBase(xy_yaw=other.base_xy_yaw).translation()
        towards = p_BO[:2] / np.linalg.norm(p_BO[:2])
        np.testing.assert_allclose(
            dut[:2] / np.linalg.norm(dut[:2]), towards, atol=1e-12
        )
    np.testing.assert_array_equal(
        tool_axis(arm=arms[0], others=[]), [0.0, 0.0, -1.0]
    )


def test_the_servos_are_given_the_leaned_axes():
    scenario = Scenario()
    nominal = make_nominal_servo(
        scenario=scenario, rng=np.random.default_rng(0)
    )
    for arm, config in zip(nominal.arms, scenario.arms, strict=True):
        others = [a for a in scenario.arms if a is not config]
        np.testing.assert_array_equal(
            arm.tool_axis_B, tool_axis(arm=config, others=others)
        )


@pytest.mark.parametrize("separation", [0.16, 0.20])
def test_the_lean_keeps_two_pushers_on_one_face_apart(separation):
    """Both fingertips 5 cm above the table, ``separation`` apart on a face
    0.5 m out: with the tools vertical the arms' collision shapes overlap;
    with the servo's axes they stand at least 4 cm apart."""
    scenario = Scenario()
    cell = CellArms(arms=scenario.arms)
    configs = scenario.arms
    plants = [MakeArmControlPlant(arm_config=a) for a in configs]
    points = [
        np.array([0.5, y, 0.05]) for y in (separation / 2, -separation / 2)
    ]
    found = {}
    for name, axes in (
        ("vertical", [np.array([0.0, 0.0, -1.0])] * 2),
        (
            "leaned",
            [
                tool_axis(arm=configs[0], others=[configs[1]]),
                tool_axis(arm=configs[1], others=[configs[0]]),
            ],
        ),
    ):
        q = []
        for k, config in enumerate(configs):
            X_WB = X_WBase(xy_yaw=config.base_xy_yaw)
            q.append(
                fingertip_ik(
                    plant=plants[k],
                    p_BF=X_WB.inverse() @ points[k],
                    axis_B=axes[k],
                )
            )
        # The scene's own collision shapes (test_arm_clearance checks the
        # cell's distance against the scene's).
        found[name] = cell.clearance(q=q)
    assert found["vertical"] < 0.0
    assert found["leaned"] > 0.04


def test_the_lean_follows_the_markers_distance():
    assert lean_factor(distance=0.2) == 1.0
    assert lean_factor(distance=NEAR) == 1.0
    assert lean_factor(distance=FAR) == 0.0
    assert lean_factor(distance=0.8) == 0.0
    assert lean_factor(distance=0.5 * (NEAR + FAR)) == pytest.approx(0.5)
    assert lean_factor(distance=math.nan) == 0.0
    full = tool_axis(arm=Scenario().arms[0], others=[Scenario().arms[1]])
    np.testing.assert_allclose(
        leaned_axis(full_axis=full, factor=1.0), full, atol=1e-12
    )
    np.testing.assert_allclose(
        leaned_axis(full_axis=full, factor=0.0), [0, 0, -1], atol=1e-12
    )
    half = leaned_axis(full_axis=full, factor=0.5)
    assert math.degrees(math.acos(-half[2])) == pytest.approx(
        TOOL_LEAN_DEG / 2, abs=1e-9
    )


@pytest.mark.parametrize("distance, leaned", [(0.2, True), (0.8, False)])
def test_tool_lean_system(distance, leaned):
    scenario = Scenario()
    arms = tuple(a.name for a in scenario.arms)
    full = [
        tool_axis(arm=scenario.arms[0], others=[scenario.arms[1]]),
        tool_axis(arm=scenario.arms[1], others=[scenario.arms[0]]),
    ]
    dut = ToolLean(arms=arms, full_axes=full)
    context = dut.CreateDefaultContext()
    dut.GetInputPort(f"{arms[0]}_p_ClT").FixValue(context, [0.1, 0.0, 2.0])
    dut.GetInputPort(f"{arms[1]}_p_ClT").FixValue(
        context, [0.1 + distance, 0.0, 2.0]
    )
    for arm, axis in zip(arms, full, strict=True):
        z = dut.GetOutputPort(f"{arm}_z_des").Eval(context)
        expected = axis if leaned else [0.0, 0.0, -1.0]
        np.testing.assert_allclose(z, expected, atol=1e-12)


def test_the_park_controller_connects_the_lean():
    from push_servo.park.diagram import BuildParkDiagram

    built = BuildParkDiagram(
        scenario=load_scenario(overrides=["perception.mode=projected"])
    )
    dot = built.diagram.GetGraphvizString(max_depth=3)
    assert "tool_lean" in dot
    for arm in Scenario().arms:
        assert f"{arm.name}_z_des" in dot


def test_the_axes_are_computed_once_per_frame():
    """The 500 Hz controllers read the axes at every tick; they depend on
    the markers only, so a new time alone does not compute them again."""
    scenario = Scenario()
    arms = tuple(a.name for a in scenario.arms)
    dut = ToolLean(
        arms=arms,
        full_axes=[
            tool_axis(arm=scenario.arms[0], others=[scenario.arms[1]]),
            tool_axis(arm=scenario.arms[1], others=[scenario.arms[0]]),
        ],
    )
    calls = []
    factor = dut.factor
    dut.factor = lambda context: calls.append(1) or factor(context)
    context = dut.CreateDefaultContext()
    dut.GetInputPort(f"{arms[0]}_p_ClT").FixValue(context, [0.0, 0.0, 2.0])
    dut.GetInputPort(f"{arms[1]}_p_ClT").FixValue(context, [0.2, 0.0, 2.0])
    port = dut.GetOutputPort(f"{arms[0]}_z_des")
    for t in (0.0, 0.002, 0.004):
        context.SetTime(t)
        port.Eval(context)
    assert len(calls) == 1
    dut.GetInputPort(f"{arms[1]}_p_ClT").FixValue(context, [0.5, 0.0, 2.0])
    np.testing.assert_allclose(port.Eval(context), [0, 0, -1], atol=1e-12)
    assert len(calls) == 2
