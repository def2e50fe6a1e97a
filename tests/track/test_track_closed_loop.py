"""P2 sec. III-F on one iiwa, through the real cameras and OpenCV: the
tool marker tracks the 0.2 m circle at w = 1 rad/s with a 20 % inertia
error, a 5 % stereo-rig error and a rotation prior 10 deg off, and the
stereo head is moved at t = 4 s and t = 7 s without telling the
controller. All assertions come from one run (the ``default_run``
fixture)."""

import numpy as np
import pytest

from push_servo.track.report import (
    RECOVERY_THRESHOLD,
    recovery_time,
    task_errors,
    window_stats,
)

TASK_LIMIT = 0.005  # m
RECOVERY_LIMIT = 2.0  # s


@pytest.fixture(scope="module")
def run(default_run):
    return default_run


@pytest.fixture(scope="module")
def error(run):
    return np.linalg.norm(task_errors(logs=run.logs), axis=1)


def test_scenario_is_the_p2_reproduction(run):
    s = run.built.scenario
    assert s.track.omega == 1.0 and s.track.radius == 0.2
    assert s.controller.inertia_error == pytest.approx(0.2)
    assert s.controller.rig_error == pytest.approx(0.05)
    assert run.logs.change_times == [4.0, 7.0]
    assert run.simulated == pytest.approx(10.0)
    # The marker was seen (by both cameras) the whole time.
    assert np.mean(run.logs.valid > 0.5) > 0.99


def test_task_error_after_2_s_is_under_5_mm(run, error):
    t = run.logs.t
    stats = window_stats(t=t, err=error, start=2.0, stop=t[-1] + 1e-9)
    assert stats["rms"] < TASK_LIMIT, stats
    # Before the first head move the tracking has settled completely.
    before = window_stats(t=t, err=error, start=2.0, stop=4.0)
    assert before["max"] < TASK_LIMIT, before


@pytest.mark.parametrize("index", [0, 1])
def test_back_under_5_mm_within_2_s_after_each_head_move(run, error, index):
    t = run.logs.t
    changes = run.logs.change_times
    t_change = changes[index]
    t_next = changes[index + 1] if index + 1 < len(changes) else t[-1] + 1e-9
    settled = window_stats(t=t, err=error, start=t_change + 2.0, stop=t_next)
    assert settled["rms"] < TASK_LIMIT, settled
    recovery = recovery_time(
        t=t,
        err=error,
        t_change=t_change,
        t_end=t_next,
        threshold=RECOVERY_THRESHOLD,
    )
    assert recovery is not None and recovery < RECOVERY_LIMIT, recovery
    report = run.report["recovery"]["changes"][index]
    assert report["recovery_time_s"] == recovery


def test_visual_error_is_small(run):
    # The controller's own error (what it sees, in pixels) after 2 s.
    assert run.report["visual_after_settle"]["rms_px"] < 2.0


def test_torques_never_exceed_the_effort_limits(run):
    limits = run.built.controller.effort_limits()
    tau = run.logs.tau
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= limits + 1e-9)
    # The limits are the model's (320 N m at the base), not zeros.
    assert limits[0] == pytest.approx(320.0)
    assert run.report["torque"]["within_limits"]


def test_controller_inputs_are_the_allowed_signals(run):
    # The uncalibrated boundary (docs/architecture.md): the controller
    # reads its arm's state, the stereo visual space (from the tool
    # features and its own forward kinematics) and the visual target; no
    # ground-truth pose.
    diagram = run.built.diagram
    sources = {
        (dst.get_name(), dst.get_input_port(i).get_name()): (
            src.get_name(),
            src.get_output_port(j).get_name(),
        )
        for (dst, i), (src, j) in diagram.connection_map().items()
    }
    controller = run.built.controller.get_name()
    feeds = {
        port: sources[(controller, port)]
        for port in ("arm_state", "X_s", "X_s_valid", "J_img", "X_sd")
    }
    assert feeds["arm_state"][0] == "plant"
    assert feeds["arm_state"][1].endswith("iiwa_left_state")
    for port in ("X_s", "X_s_valid", "J_img"):
        assert feeds[port][0] == "iiwa_left_stereo_visual_space"
    assert feeds["X_sd"][0] == "desired_visual_trajectory"
    stereo_inputs = {
        port: src
        for (dst, port), (src, _) in sources.items()
        if dst == "iiwa_left_stereo_visual_space"
    }
    assert stereo_inputs == {
        "left_pixel": "left_tool_features",
        "right_pixel": "right_tool_features",
        "left_pixel_valid": "left_tool_features",
        "right_pixel_valid": "right_tool_features",
        "p_WT": "iiwa_left_tool_point_kinematics",
    }
