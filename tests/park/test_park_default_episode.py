"""The default scenario end to end: the arms park the box from images.

One episode (about 30 s simulated, a few minutes of wall time) is shared by
the assertions. Ground truth is read here, on the test side only.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from push_servo.park.diagram import BuildParkDiagram, box_pose_errors
from push_servo.park.plots import write_park_plots
from push_servo.park.supervisor import Phase
from push_servo.scene.scenario import Scenario


def arm_touches(*, plant, scene_graph, context, arms):
    """Pairs (arm, other) in contact, other being the table or the other
    arm; the fingertips touching the box are expected."""
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context)
    )
    owner = {}
    for arm in arms:
        for instance in (arm.iiwa, arm.tool):
            for body_index in plant.GetBodyIndices(instance):
                body = plant.get_body(body_index)
                for geometry in plant.GetCollisionGeometriesForBody(body):
                    owner[geometry] = arm.config.name
    table = plant.GetModelInstanceByName("table")
    for body_index in plant.GetBodyIndices(table):
        for geometry in plant.GetCollisionGeometriesForBody(
            plant.get_body(body_index)
        ):
            owner[geometry] = "table"
    touching = set()
    for pair in query.ComputePointPairPenetration():
        a, b = owner.get(pair.id_A), owner.get(pair.id_B)
        if a and b and a != b:
            touching.add(tuple(sorted((a, b))))
    return touching


@pytest.fixture(scope="module")
def episode():
    scenario = Scenario()
    built = BuildParkDiagram(scenario=scenario)
    simulator = Simulator(built.diagram)
    context = simulator.get_context()
    plant = built.scene.plant
    controller_context = built.controller.GetMyContextFromRoot(context)
    phase_port = built.controller.GetOutputPort("phase")
    tilts, touches = [], set()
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
        touches |= arm_touches(
            plant=plant,
            scene_graph=built.scene.scene_graph,
            context=context,
            arms=built.scene.arms,
        )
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
    return dict(
        position=position,
        yaw=yaw,
        tilts=np.array(tilts),
        touches=touches,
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
    assert not episode["touches"], episode["touches"]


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
