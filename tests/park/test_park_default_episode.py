"""The default scenario end to end: the arms park the box from images.

One episode (about 30 s simulated, a few minutes of wall time) is shared by
the assertions. Ground truth is read here, on the test side only.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from push_servo.park.contact_monitor import contact_summary
from push_servo.park.diagram import BuildParkDiagram, box_pose_errors
from push_servo.park.phases import Phase
from push_servo.park.plots import write_park_plots
from push_servo.scene.scenario import Scenario


@pytest.fixture(scope="module")
def episode():
    scenario = Scenario()
    built = BuildParkDiagram(scenario=scenario)
    simulator = Simulator(built.diagram)
    context = simulator.get_context()
    plant = built.scene.plant
    controller_context = built.controller.GetMyContextFromRoot(context)
    phase_port = built.controller.GetOutputPort("phase")
    tilts = []
    t = 0.0
    while t < scenario.park.max_time:
        t += 0.5
        simulator.AdvanceTo(t)
        _, _, tilt = box_pose_errors(
            plant=plant,
            plant_context=plant.GetMyContextFromRoot(context),
            scenario=scenario,
        )
        tilts.append(tilt)
        if Phase(int(phase_port.Eval(controller_context)[0])) in (
            Phase.DONE,
            Phase.FAILED,
        ):
            break
    position, yaw, _ = box_pose_errors(
        plant=plant,
        plant_context=plant.GetMyContextFromRoot(context),
        scenario=scenario,
    )
    phase = Phase(int(phase_port.Eval(controller_context)[0]))
    monitor = built.contact_monitor
    contacts = contact_summary(
        monitor.get_output_port().Eval(monitor.GetMyContextFromRoot(context))
    )
    return dict(
        position=position,
        yaw=yaw,
        tilts=np.array(tilts),
        contacts=contacts,
        phase=phase,
        built=built,
        context=context,
    )


def test_box_ends_at_its_goal(episode):
    assert episode["phase"] == Phase.DONE
    assert episode["position"] < 0.01, f"{episode['position']:.4f} m"
    assert abs(episode["yaw"]) < 2.0, f"{episode['yaw']:.2f} deg"


def test_box_never_tilts(episode):
    assert episode["tilts"].max() < 5.0


def test_arms_touch_neither_the_table_nor_each_other(episode):
    """The contact monitor (100 Hz, ground truth): the tools touch the box,
    and no arm touches the table, the other arm, or the box with a link."""
    contacts = episode["contacts"]
    assert contacts["tool_box"]["samples"] > 100, contacts
    for kind in ("arm_arm", "arm_table", "arm_box"):
        assert contacts[kind]["samples"] == 0, contacts


def test_plots_are_written(episode, tmp_path):
    paths = write_park_plots(
        built=episode["built"], context=episode["context"], out_dir=tmp_path
    )
    assert [p.name for p in paths] == [
        "image_paths.png",
        "polar_state.png",
        "tool_velocities.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in paths)
