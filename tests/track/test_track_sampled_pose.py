"""SampledPose: the head pose held between camera frames."""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from push_servo.track.sampled_pose import SampledPose

PERIOD = 0.04


def pose(angle):
    return RigidTransform(RollPitchYaw(angle, -0.5, 2.0), [0.3, -0.2, 1.4])


def test_samples_at_initialization_and_holds_between_frames():
    dut = SampledPose(period=PERIOD)
    dut.set_name("dut")
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    dut.get_input_port().FixValue(context, pose(0.1))
    simulator.Initialize()
    out = dut.get_output_port().Eval(context)
    np.testing.assert_allclose(
        out.GetAsMatrix4(), pose(0.1).GetAsMatrix4(), atol=1e-15
    )
    # The pose changes between frames: the output keeps the sampled one...
    simulator.AdvanceTo(0.25 * PERIOD)
    dut.get_input_port().FixValue(context, pose(0.3))
    simulator.AdvanceTo(0.75 * PERIOD)
    out = dut.get_output_port().Eval(context)
    np.testing.assert_allclose(
        out.GetAsMatrix4(), pose(0.1).GetAsMatrix4(), atol=1e-15
    )
    # ... until the next frame's sample.
    simulator.AdvanceTo(1.5 * PERIOD)
    out = dut.get_output_port().Eval(context)
    np.testing.assert_allclose(
        out.GetAsMatrix4(), pose(0.3).GetAsMatrix4(), atol=1e-15
    )
