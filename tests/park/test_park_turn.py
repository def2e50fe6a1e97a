"""TURN: the arms turn the box in place before the push."""

import dataclasses as dc
import math

import numpy as np
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import Simulator

from push_servo.park.diagram import BuildParkDiagram
from push_servo.park.phases import Phase
from push_servo.scene.scenario import Scenario


def test_the_couple_turns_the_box_to_the_goal_heading_in_place():
    scenario = Scenario()
    # Campaign seed 3's start: 0.12 m from the goal, 27 deg off its heading
    # and 37 deg from facing it. One push cannot park it; turn_above_deg
    # makes the test independent of that prediction.
    start = [0.625, 0.021, 117.1]
    scenario.box = dc.replace(scenario.box, start=start)
    scenario.park = dc.replace(scenario.park, turn_above_deg=10.0)
    park = BuildParkDiagram(scenario=scenario)
    simulator = Simulator(park.diagram)
    context = simulator.get_context()
    plant = park.scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    box = plant.GetBodyByName("box", park.scene.box)
    phase_port = park.controller.GetOutputPort("phase")
    controller_context = park.controller.GetMyContextFromRoot(context)
    seen, tilt, t = set(), 0.0, 0.0
    while t < 14.0:
        t += 0.1
        simulator.AdvanceTo(t)
        phase = Phase(int(phase_port.Eval(controller_context)[0]))
        seen.add(phase)
        rpy = RollPitchYaw(
            plant.EvalBodyPoseInWorld(plant_context, box).rotation()
        )
        tilt = max(tilt, abs(rpy.roll_angle()), abs(rpy.pitch_angle()))
        if Phase.TURN in seen and phase != Phase.TURN:
            break
    assert Phase.TURN in seen and phase == Phase.RETREAT
    # The turn's goal, in the image: the motion axis points at the goal
    # centre (alpha_bar = 0), to within turn_tol_deg (3) and the image's
    # noise.
    state = park.controller.GetOutputPort("polar_state").Eval(
        controller_context
    )
    assert abs(math.degrees(state[1])) < 4.0
    # Ground truth (test side): the box turned the right way, by more than
    # 25 deg, and no further than facing the goal in the world (the image
    # angle under the slanted view is not the world angle: here alpha_bar
    # = 0 is reached at about 87 deg, the world facing at 80 deg); its
    # centre stayed put and it stayed flat.
    X_WB = plant.EvalBodyPoseInWorld(plant_context, box)
    yaw = math.degrees(RollPitchYaw(X_WB.rotation()).yaw_angle())
    goal = scenario.box.goal
    bearing = math.degrees(math.atan2(goal[1] - start[1], goal[0] - start[0]))
    assert goal[2] + bearing - 3.0 < yaw < start[2] - 25.0
    moved = np.linalg.norm(X_WB.translation()[:2] - start[:2])
    assert moved < 0.015
    assert math.degrees(tilt) < 1.0
