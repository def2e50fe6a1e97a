"""The kinematic ceiling (issue 14): the planner's moves carried out by
ideal pushers, so that a campaign counts apart the tasks that even they
cannot park."""

import dataclasses as dc
import math

import numpy as np
import pytest

from push_servo.campaign.outputs import summarize
from push_servo.park.ceiling import (
    POSITION_TOL,
    YAW_TOL_DEG,
    ideal_episode,
    pose_of,
    top_corners_W,
)
from push_servo.park.fair_setup import footprint
from push_servo.scene.scenario import Scenario


def test_pose_of_inverts_the_corners():
    rng = np.random.default_rng(3)
    size = (0.4, 0.3, 0.15)
    for _ in range(20):
        pose = [*rng.uniform(-1, 1, 2), rng.uniform(-180, 180)]
        corners = top_corners_W(size=size, pose=pose)
        # The same footprint as the scene's (fair_setup), at the top.
        np.testing.assert_allclose(
            corners[:, :2], footprint(size=size[:2], pose=pose), atol=1e-12
        )
        np.testing.assert_allclose(corners[:, 2], size[2])
        dut = pose_of(xy=corners[:, :2], size=size)
        np.testing.assert_allclose(dut[:2], pose[:2], atol=1e-12)
        assert (dut[2] - pose[2] + 180) % 360 - 180 == pytest.approx(0.0)


def test_ideal_pushers_park_the_default_task():
    """The default episode's task, which the loop parks (4.2 mm): the
    ideal pushers park it too, within the campaign's tolerances."""
    dut = ideal_episode(scenario=Scenario())
    assert dut.parked and dut.reason == ""
    assert dut.position_error < POSITION_TOL
    assert abs(dut.yaw_error_deg) < YAW_TOL_DEG
    assert 1 <= dut.moves <= 3


def test_a_task_towards_the_arms_is_beyond_the_ceiling():
    """A goal nearer the arms than the start: pushers only push, so no
    move of the planner gets there; the ideal episode names why."""
    scenario = Scenario()
    goal = scenario.box.goal
    start = [goal[0] + 0.2, goal[1], goal[2]]
    scenario = dc.replace(scenario, box=dc.replace(scenario.box, start=start))
    dut = ideal_episode(scenario=scenario)
    assert not dut.parked
    assert dut.reason.startswith(("refused", "a push made no progress"))
    assert dut.position_error == pytest.approx(0.2, abs=0.05)


def _report(seed, *, success, ideal):
    return {
        "seed": seed,
        "drawn": {},
        "success": success,
        "final_position_error_m": 0.0 if success else 0.1,
        "final_yaw_error_deg": 0.0,
        "max_box_tilt_deg": 0.0,
        "time_to_converge_s": 1.0,
        "plan_prediction": {"converges": True},
        "failure_reason": None if success else "slip",
        "realtime_factor": 1.0,
        "ideal": ideal,
    }


def test_the_summary_counts_the_ceiling_apart():
    beyond = {"parked": False, "reason": "refused after 0 moves: x"}
    reports = [
        _report(1, success=True, ideal=None),
        _report(2, success=False, ideal=beyond),
        _report(3, success=False, ideal={"parked": True, "reason": ""}),
        _report(4, success=True, ideal=None),
    ]
    dut = summarize(reports)
    assert dut["success_rate"] == pytest.approx(0.5)
    assert dut["ceiling"] == 1 and dut["ceiling_seeds"] == [2]
    assert dut["feasible_success_rate"] == pytest.approx(2 / 3)
    ceiling = {f["seed"]: f["ceiling"] for f in dut["failures"]}
    assert ceiling == {2: beyond["reason"], 3: None}
    assert math.isfinite(dut["position_error_m"]["max"])
