"""Feature loss: a panel hides the scene from the head during the push.

The arms hold still while the box and the markers are hidden (P2 sec. V)
and the push resumes when they are seen again.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from push_servo.park.diagram import BuildParkDiagram, box_pose_errors
from push_servo.park.phases import Phase
from push_servo.scene.scenario import load_scenario

HIDDEN = (12.0, 14.0)


@pytest.fixture(scope="module")
def episode():
    scenario = load_scenario(
        overrides=[
            f"occluder.start={HIDDEN[0]}",
            f"occluder.stop={HIDDEN[1]}",
        ]
    )
    built = BuildParkDiagram(scenario=scenario)
    simulator = Simulator(built.diagram)
    context = simulator.get_context()
    plant = built.scene.plant
    controller_context = built.controller.GetMyContextFromRoot(context)
    phase_port = built.controller.GetOutputPort("phase")

    def fingertips():
        plant_context = plant.GetMyContextFromRoot(context)
        return np.array(
            [
                plant.CalcPointsPositions(
                    plant_context,
                    plant.GetFrameByName("fingertip", arm.tool),
                    [0, 0, 0],
                    plant.world_frame(),
                ).ravel()
                for arm in built.scene.arms
            ]
        )

    # The first frame without the box is taken at the first camera sample
    # after the panel arrives; the arms hold from the next controller tick.
    hidden_from = HIDDEN[0] + 0.1
    t, reference, moved, phases = 0.0, None, 0.0, []
    while t < scenario.park.max_time:
        t = round(t + 0.25, 6)
        simulator.AdvanceTo(t)
        phase = Phase(int(phase_port.Eval(controller_context)[0]))
        if hidden_from <= t <= HIDDEN[1]:
            phases.append(phase)
            if reference is None:
                reference = fingertips()
            moved = max(
                moved, np.linalg.norm(fingertips() - reference, axis=1).max()
            )
        if phase in (Phase.DONE, Phase.FAILED):
            break
    position, yaw, _ = box_pose_errors(
        plant=plant,
        plant_context=plant.GetMyContextFromRoot(context),
        scenario=scenario,
    )
    return dict(
        moved=moved, phases=phases, phase=phase, position=position, yaw=yaw
    )


def test_the_panel_comes_while_the_push_is_under_way(episode):
    assert episode["phases"] and all(p == Phase.PUSH for p in episode["phases"])


def test_arms_hold_still_while_hidden(episode):
    assert episode["moved"] < 0.01, f"the arms moved {episode['moved']:.4f} m"


def test_push_resumes_and_parks_the_box(episode):
    assert episode["phase"] == Phase.DONE
    assert episode["position"] < 0.01 and abs(episode["yaw"]) < 2.0
