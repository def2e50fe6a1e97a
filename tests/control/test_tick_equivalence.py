"""The controller tick computes what it computed before issue 13's
speed-ups: ``tick_trajectory.run_ticks`` (``dut`` on scripted inputs,
400 ticks) against the torques and states recorded with the earlier
tick (``data/tick_reference.npz``).

The states (theta_hat, the tracking memory) agree to 1e-12 relative. The
torques are more sensitive to rounding: qddot_r is a difference of
qdot_r over one period (a factor 1 / h = 500), and one segment runs
next to the straight-arm singularity, where qdot_r = J^# ... amplifies
rounding by J's condition number. There the same SVD formula evaluated
on J^T instead of J (as exact, other rounding) moves tau by 3.9e-11
relative; the normal-equations J^# (``damped_inverse``) moves it by
3.6e-11. Hence 1e-10 for tau.

The reference was recorded before the elbow's bend limit
(``elbow_limited_reference``), which that segment reaches: it is off
here (``test_elbow_limit`` tests it).
"""

import numpy as np
from tick_trajectory import REFERENCE, relative_differences, run_ticks

from push_servo.control.adaptive_law import AdaptiveGains

TOLERANCE = {"tau": 1e-10, "theta_hat": 1e-12, "tracking": 1e-12}


def test_same_torques_and_states_as_before():
    with np.load(REFERENCE) as data:
        reference = dict(data)
    errors = relative_differences(
        run_ticks(gains=AdaptiveGains(elbow_joint=None)), reference
    )
    assert all(errors[name] < TOLERANCE[name] for name in errors), errors
