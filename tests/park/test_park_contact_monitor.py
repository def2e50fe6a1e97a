"""ContactMonitor: contact classes and what it records in a resting scene."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from push_servo.park.contact_monitor import ContactMonitor, contact_summary
from push_servo.scene.builder import AddHoldingControllers, AddScene
from push_servo.scene.scenario import Scenario


def _scene_with_monitor():
    """The held scene (no cameras) with a ContactMonitor: (diagram, scene,
    monitor)."""
    scenario = Scenario(cameras_enabled=False)
    builder = DiagramBuilder()
    scene = AddScene(builder=builder, scenario=scenario)
    AddHoldingControllers(builder=builder, scene=scene)
    dut = builder.AddSystem(ContactMonitor(scene=scene))
    builder.Connect(
        scene.plant.get_contact_results_output_port(), dut.get_input_port()
    )
    return builder.Build(), scene, dut


@pytest.fixture(scope="module")
def resting():
    diagram, scene, dut = _scene_with_monitor()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.5)
    context = dut.GetMyContextFromRoot(simulator.get_context())
    return dut, scene, dut.get_output_port().Eval(context)


def test_classes_of_instance_pairs(resting):
    dut, scene, _ = resting
    left, right = scene.arms
    table = scene.plant.GetModelInstanceByName("table")
    assert dut.classify(left.tool, scene.box) == "tool_box"
    assert dut.classify(scene.box, right.iiwa) == "arm_box"
    assert dut.classify(left.iiwa, right.tool) == "arm_arm"
    assert dut.classify(left.tool, right.iiwa) == "arm_arm"
    assert dut.classify(left.iiwa, left.tool) is None
    assert dut.classify(right.tool, table) == "arm_table"
    assert dut.classify(scene.box, table) is None


def test_resting_scene_records_no_contact_class(resting):
    """The box rests on the table (not a recorded class) and the held arms
    touch nothing: every class stays at zero."""
    _, _, values = resting
    summary = contact_summary(values)
    assert all(c["samples"] == 0 for c in summary.values()), summary
    assert all(c["first_time_s"] is None for c in summary.values())


def test_box_placed_on_a_fingertip_is_a_tool_box_contact():
    """Drop the box onto the left fingertip: the monitor sees tool_box."""
    diagram, scene, dut = _scene_with_monitor()
    context = diagram.CreateDefaultContext()
    plant = scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    tip = plant.GetFrameByName("fingertip", scene.arms[0].tool)
    p_WT = tip.CalcPoseInWorld(plant_context).translation()
    box = plant.GetBodyByName("box")
    X_WB = plant.GetFreeBodyPose(plant_context, box)
    # The box's bottom face 1 cm into the fingertip sphere.
    height = Scenario().box.size[2]
    X_WB.set_translation(p_WT + [0, 0, height / 2 + 0.02 - 0.01])
    plant.SetFreeBodyPose(plant_context, box, X_WB)
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.05)
    summary = contact_summary(
        dut.get_output_port().Eval(dut.GetMyContextFromRoot(context))
    )
    assert summary["tool_box"]["samples"] > 0
    assert summary["tool_box"]["max_force_N"] > 0.0
    named = contact_summary(
        dut.get_output_port().Eval(dut.GetMyContextFromRoot(context)),
        plant=plant,
    )["tool_box"]
    # The first contact: at the start, between the box and the fingertip.
    assert 0.0 <= named["first_time_s"] < 0.02
    assert sorted(named["first_bodies"]) == sorted(
        [
            "box::box",
            plant.GetModelInstanceName(scene.arms[0].tool)
            + "::"
            + tip.body().name(),
        ]
    )
    assert summary["arm_arm"]["first_bodies"] is None


def test_summary_layout():
    values = np.arange(20.0)
    summary = contact_summary(values)
    assert list(summary) == ["tool_box", "arm_box", "arm_arm", "arm_table"]
    assert summary["arm_arm"] == {
        "max_force_N": 10.0,
        "samples": 11,
        "first_time_s": 12.0,
        "first_bodies": [13, 14],
    }
