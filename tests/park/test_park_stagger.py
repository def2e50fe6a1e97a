"""The move over to the next contacts, one arm after the other when one
would end where the other stands (``motion.stagger``)."""

import numpy as np

from push_servo.park.motion import stagger, start_segment
from push_servo.park.phases import ArmState


def _arm(start, end):
    arm = ArmState()
    start_segment(
        arm,
        start=np.array(start, float),
        end=np.array(end, float),
        clock=2.0,
        speed=0.1,
        min_time=0.5,
    )
    return arm


def test_the_arm_that_ends_where_the_other_stands_waits():
    """The left marker goes over the box to its far face; the right one
    ends 5 cm from where the left stands (they stand 0.18 m apart): the
    right starts when the left has left."""
    left = _arm([-0.04, -0.21, 0.24], [-0.10, 0.27, 0.24])
    right = _arm([0.13, -0.19, 0.24], [0.0, -0.23, 0.24])
    stagger([left, right])
    assert left.t0 == 2.0
    assert right.t0 == left.t0 + left.T


def test_arms_that_keep_their_sides_move_together():
    left = _arm([-0.15, -0.20, 0.24], [-0.14, -0.22, 0.24])
    right = _arm([0.15, -0.20, 0.24], [0.14, -0.22, 0.24])
    stagger([left, right])
    assert left.t0 == right.t0 == 2.0
