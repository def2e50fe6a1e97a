"""The controller tick computes what it computed before issue 13's
speed-ups: ``tick_trajectory.run_ticks`` (``dut`` on scripted inputs,
400 ticks) against the torques and states recorded with the earlier
tick (``data/tick_reference.npz``)."""

import numpy as np
from tick_trajectory import REFERENCE, relative_differences, run_ticks


def test_same_torques_and_states_as_before():
    with np.load(REFERENCE) as data:
        reference = dict(data)
    errors = relative_differences(run_ticks(), reference)
    assert max(errors.values()) < 1e-12, errors
