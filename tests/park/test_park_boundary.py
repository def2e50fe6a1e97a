"""The parking controller sees only what a real bench would give it."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from push_servo.park.controller import feature_input_names
from push_servo.park.diagram import BuildParkDiagram
from push_servo.park.phases import Phase
from push_servo.perception.projected_features import ProjectedFeatures
from push_servo.scene.scenario import Scenario, load_scenario

ARMS = ["iiwa_left", "iiwa_right"]


@pytest.fixture(scope="module")
def park():
    return BuildParkDiagram(scenario=Scenario())


@pytest.fixture(scope="module", params=[False, True], ids=["", "fiducials"])
def projected(request):
    """perception.mode: projected (with and without fiducials)."""
    overrides = ["perception.mode=projected"]
    if request.param:
        overrides.append("fiducials=true")
    return BuildParkDiagram(
        scenario=load_scenario(overrides=overrides, run_key="park.max_time")
    )


def test_controller_inputs_are_exactly_the_allowed_signals(park):
    dut = park.controller
    inputs = {
        dut.get_input_port(i).get_name() for i in range(dut.num_input_ports())
    }
    assert inputs == {
        "left_image",
        "right_image",
        "iiwa_left_state",
        "iiwa_right_state",
    }


def test_controller_is_wired_to_cameras_and_joint_states_only(park):
    diagram = park.diagram
    plant = park.scene.plant
    allowed = {
        diagram.GetSubsystemByName("left_image_hold").get_output_port(),
        diagram.GetSubsystemByName("right_image_hold").get_output_port(),
    } | {plant.get_state_output_port(arm.iiwa) for arm in park.scene.arms}
    allowed = {(p.get_system().get_name(), p.get_name()) for p in allowed}
    for (src, src_port), (dst, dst_port) in _connections(diagram):
        if dst == "park_controller":
            assert (src, src_port) in allowed, f"{src}.{src_port} -> {dst_port}"


def test_projected_mode_gives_the_controller_pixels_only(projected):
    """With projected features the controller's inputs are the feature
    systems' pixels and flags (no image, no pose, no camera), fed only by
    the bench's ProjectedFeatures, and nothing inside it projects."""
    dut = projected.controller
    inputs = {
        dut.get_input_port(i).get_name() for i in range(dut.num_input_ports())
    }
    fiducials = projected.scenario.fiducials
    expected = {
        name for name, _ in feature_input_names(arms=ARMS, fiducials=fiducials)
    }
    assert ("left_fiducials" in expected) == fiducials
    assert inputs == expected | {f"{arm}_state" for arm in ARMS}
    plant = projected.scene.plant
    states = {
        (plant.get_name(), plant.get_state_output_port(arm.iiwa).get_name())
        for arm in projected.scene.arms
    }
    for (src, src_port), (dst, dst_port) in _connections(projected.diagram):
        if dst == "park_controller":
            if src in ("left_projected_features", "right_projected_features"):
                assert dst_port.startswith(src.split("_")[0]), dst_port
            else:
                assert (src, src_port) in states, f"{src}.{src_port}"
    assert ProjectedFeatures not in {type(s) for s in dut.GetSystems()}
    systems = [s.get_name() for s in projected.diagram.GetSystems()]
    assert not any("camera" in name for name in systems), systems


def test_projected_mode_plans_from_the_first_frames(projected):
    simulator = Simulator(projected.diagram)
    simulator.AdvanceTo(0.2)
    dut = projected.controller
    sub = dut.GetMyContextFromRoot(simulator.get_context())
    assert dut.GetOutputPort("plan").Eval(sub)[0] == 1.0, "no feasible plan"
    assert Phase(int(dut.GetOutputPort("phase").Eval(sub)[0])) == Phase.ABOVE


def _connections(diagram):
    for (out_system, out_index), (in_system, in_index) in (
        (k, v) for v, k in diagram.connection_map().items()
    ):
        yield (
            (
                out_system.get_name(),
                out_system.get_output_port(out_index).get_name(),
            ),
            (
                in_system.get_name(),
                in_system.get_input_port(in_index).get_name(),
            ),
        )


def test_plan_from_the_first_images(park):
    """After the first frames the supervisor has a feasible plan whose
    pushed face looks towards the arms, and the arms start the approach."""
    simulator = Simulator(park.diagram)
    simulator.AdvanceTo(0.2)
    context = simulator.get_context()
    dut = park.controller
    sub = dut.GetMyContextFromRoot(context)
    plan = dut.GetOutputPort("plan").Eval(sub)
    assert plan[0] == 1.0, "no feasible plan"
    assert Phase(int(dut.GetOutputPort("phase").Eval(sub)[0])) == Phase.ABOVE
    # Ground truth, test side: the pushing points lie on the box face that
    # faces the robots (the one with the smallest x in the world).
    plant = park.scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    X_WB = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("box"))
    for P_obj in (plan[3:5], plan[5:7]):
        p_W = X_WB @ np.array([P_obj[0], P_obj[1], 0.0])
        faces = [
            X_WB @ np.array(c)
            for c in ([0.2, 0, 0], [-0.2, 0, 0], [0, 0.15, 0], [0, -0.15, 0])
        ]
        nearest = min(faces, key=lambda f: np.linalg.norm(f[:2] - p_W[:2]))
        assert nearest[0] == min(f[0] for f in faces)
