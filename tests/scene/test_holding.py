"""Under the holding controllers the arms and the resting box stay put."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import Scenario


def fingertips_and_box(built, context):
    plant = built.scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    tips = [
        plant.CalcPointsPositions(
            plant_context,
            plant.GetFrameByName("fingertip", arm.tool),
            [0, 0, 0],
            plant.world_frame(),
        ).ravel()
        for arm in built.scene.arms
    ]
    X_WB = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("box"))
    return np.array(tips), X_WB


@pytest.fixture(scope="module")
def held_run():
    scenario = Scenario(cameras_enabled=False)
    built = BuildSceneDiagram(scenario=scenario)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    tips0, X_WB0 = fingertips_and_box(built, context)
    tip_drift, box_drift, box_turn = [], [], []
    for t in np.arange(0.1, 2.0 + 1e-9, 0.1):
        simulator.AdvanceTo(t)
        tips, X_WB = fingertips_and_box(built, context)
        tip_drift.append(np.linalg.norm(tips - tips0, axis=1).max())
        box_drift.append(
            np.linalg.norm(X_WB.translation() - X_WB0.translation())
        )
        box_turn.append(
            X_WB.rotation()
            .InvertAndCompose(X_WB0.rotation())
            .ToAngleAxis()
            .angle()
        )
    return np.array(tip_drift), np.array(box_drift), np.array(box_turn)


def test_arms_hold_within_a_millimetre(held_run):
    tip_drift, _, _ = held_run
    assert tip_drift.max() < 1e-3, f"fingertips drift {tip_drift.max():.2e} m"


def test_resting_box_stays_put(held_run):
    _, box_drift, box_turn = held_run
    assert box_drift.max() < 1e-3, f"box moves {box_drift.max():.2e} m"
    assert np.rad2deg(box_turn.max()) < 0.1
