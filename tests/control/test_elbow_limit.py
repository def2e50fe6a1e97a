"""The elbow's bend limit of the joint reference (``adaptive_law.
elbow_limited_reference``): a desired point out of reach stops the tool at
the edge of the workspace instead of taking the arm through the
straight-arm singularity."""

import dataclasses as dc
import math

import numpy as np
import pytest
from control_arms import tool_kinematics

from push_servo.control.adaptive_law import (
    AdaptiveGains,
    redundant_joint_reference,
)

E = 3  # the iiwa's elbow, joint 4
Q_REACH = np.array([0.0, 1.0, 0.0, -0.9, 0.0, 1.2, 0.0])  # bent -52 deg


def _reference(iiwa, q, v_task, gains):
    plant, instance = iiwa
    J, J_w, R_WF, _ = tool_kinematics(plant, instance, q)
    qdot_r = redundant_joint_reference(
        J=J,
        J_w=J_w,
        R_WF=R_WF,
        q=q,
        q_nominal=Q_REACH,
        v_task=v_task,
        gains=gains,
    )
    return J, qdot_r


def _outward(iiwa, q):
    """The tool point's direction away from the shoulder (stretching)."""
    plant, instance = iiwa
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, instance, q)
    W = plant.world_frame()
    p_WS = plant.GetFrameByName("iiwa_link_2", instance).CalcPoseInWorld(
        context
    )
    F = plant.GetFrameByName("iiwa_flange", instance)
    p_WT = F.CalcPoseInWorld(context).multiply(np.array([0.0, 0.0, 0.225]))
    d = p_WT - p_WS.translation()
    del W
    return d / np.linalg.norm(d)


def _with_bend(bend_deg):
    q = Q_REACH.copy()
    q[E] = -math.radians(bend_deg)
    return q


def test_far_from_the_limit_the_reference_is_unchanged(iiwa):
    q = _with_bend(52.0)
    v = 0.1 * _outward(iiwa, q)
    J, free = _reference(iiwa, q, v, AdaptiveGains(elbow_joint=None))
    _, limited = _reference(iiwa, q, v, AdaptiveGains())
    np.testing.assert_array_equal(limited, free)
    np.testing.assert_allclose(J @ limited, v, atol=1e-10)


@pytest.mark.parametrize("bend_deg", [5.0, 10.0, 14.9])
def test_inside_the_limit_the_elbow_bends_back(iiwa, bend_deg):
    """Asked to stretch further, the elbow opens its bend instead (the
    tool point task gives way), at K_p (b_min - b)."""
    gains = AdaptiveGains()
    q = _with_bend(bend_deg)
    v = 0.2 * _outward(iiwa, q)
    _, free = _reference(iiwa, q, v, dc.replace(gains, elbow_joint=None))
    _, limited = _reference(iiwa, q, v, gains)
    assert -free[E] < 0.0  # the free reference stretches the elbow
    b_min = math.radians(gains.elbow_min_bend_deg)
    expected = -gains.K_p * (b_min - math.radians(bend_deg))
    assert limited[E] == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("edge", ["outer", "inner"])
def test_the_limit_fades_in_continuously(iiwa, edge):
    """qdot_r is continuous at both edges of the band (qddot_r is taken by
    differencing); at the outer edge it is the free reference."""
    gains = AdaptiveGains()
    b = gains.elbow_min_bend_deg
    if edge == "outer":
        b += gains.elbow_band_deg
    v = 0.2 * _outward(iiwa, _with_bend(b))
    eps = 1e-5
    _, above = _reference(iiwa, _with_bend(b + eps), v, gains)
    _, below = _reference(iiwa, _with_bend(b - eps), v, gains)
    _, far_above = _reference(iiwa, _with_bend(b + 100 * eps), v, gains)
    _, far_below = _reference(iiwa, _with_bend(b - 100 * eps), v, gains)
    # A jump would not shrink with the step: across the edge the change
    # over 2 eps is a hundredth of that over 200 eps, to first order.
    step = np.linalg.norm(above - below)
    assert step < 0.03 * np.linalg.norm(far_above - far_below)
    if edge == "outer":
        free = dc.replace(gains, elbow_joint=None)
        _, reference = _reference(iiwa, _with_bend(b + eps), v, free)
        np.testing.assert_array_equal(above, reference)


def test_a_sideways_task_near_the_limit_is_still_met(iiwa):
    """A tool velocity that does not stretch the elbow is realised exactly
    even inside the band."""
    q = _with_bend(18.0)
    out = _outward(iiwa, q)
    side = np.cross(out, [0.0, 0.0, 1.0])
    v = -0.1 * out + 0.05 * side / np.linalg.norm(side)  # inward, sideways
    J, limited = _reference(iiwa, q, v, AdaptiveGains())
    np.testing.assert_allclose(J @ limited, v, atol=1e-10)
