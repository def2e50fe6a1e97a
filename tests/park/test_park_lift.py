"""A push after the first starts by lifting both fingertips straight up."""

import dataclasses as dc

import numpy as np
from pydrake.systems.analysis import Simulator

from push_servo.park.diagram import BuildParkDiagram
from push_servo.park.phases import Phase
from push_servo.scene.scenario import Scenario


def _tips(park, context):
    plant = park.scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    return np.array(
        [
            plant.GetFrameByName("fingertip", arm.tool)
            .CalcPoseInWorld(plant_context)
            .translation()
            for arm in park.scene.arms
        ]
    )


def test_a_later_push_lifts_the_tips_straight_up_first():
    """After a push (here: as if one had ended at the home posture) both
    fingertips rise straight up until they stand ``clearance`` above the
    box top. A clearance of 0.2 m (the home fingertips stand 0.1 m above
    the default box) makes it a lift of 0.1 m. The true rig as the
    nominal one: the height is the top plane's, and with the default 5 %
    rig error the two lifts end 0.5 and 3 cm above it."""
    scenario = Scenario()
    scenario.park.clearance = 0.2
    scenario.controller.rig_error = 0.0
    park = BuildParkDiagram(scenario=scenario)
    simulator = Simulator(park.diagram)
    simulator.AdvanceTo(0.2)
    context = simulator.get_context()
    dut = park.controller.GetSubsystemByName("push_supervisor")
    dut_context = dut.GetMyMutableContextFromRoot(context)
    # As if one push had ended: back to WAIT with one push counted.
    state = dut.get_state(dut_context)
    dut.set_state(dut_context, dc.replace(state, phase=Phase.WAIT, pushes=1))
    start = _tips(park, context)
    simulator.AdvanceTo(0.3)
    assert Phase(int(dut.GetOutputPort("phase").Eval(dut_context)[0])) == (
        Phase.LIFT
    )
    # The lift (0.1 m at 0.15 m/s, minimum jerk: 1.25 s) and its settling.
    simulator.AdvanceTo(1.8)
    tips = _tips(park, context)
    moved = tips - start
    rise = scenario.box.size[2] + scenario.park.clearance - start[:, 2]
    assert np.all(rise > 0.09)
    # Up to the clearance over the top, within the arms' tracking.
    np.testing.assert_allclose(moved[:, 2], rise, atol=0.005)
    assert np.all(np.linalg.norm(moved[:, :2], axis=1) < 0.2 * rise)
