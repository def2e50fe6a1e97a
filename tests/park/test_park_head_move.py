"""A move of the stereo head in the middle of the push, rendered cameras.

The default scenario; at t = 16 s, while the arms push, the head turns by
5.4 deg (roll 2, pitch 4, yaw 3 about its own axes) and shifts by 3 cm,
and the controller is not told (P2 sec. III-F's change of the
extrinsics). With the fiducials on, the supervisor must see the move,
back off, carry the goal into the new view through the fiducials and park
the box at its true goal (about 28 s simulated, 3.5 minutes of wall
time). Without them the goal is defined only in the old image: the
episode must end "camera moved" at once, the arms held. Ground truth is
read here, on the test side only.
"""

import pytest

from push_servo.park.episode import run_park_episode
from push_servo.scene.scenario import load_scenario

MOVE_TIME = 16.0


MOVE = (
    "stereo_head.moves=[{time: 16.0, rotation_deg: [2.0, 4.0, 3.0],"
    " translation: [0.02, -0.02, 0.01]}]"
)


def _run(*overrides):
    scenario = load_scenario(
        overrides=[MOVE, *overrides], run_key="park.max_time"
    )
    assert scenario.perception.mode == "rendered"
    return run_park_episode(scenario=scenario, stream=None).report


@pytest.fixture(scope="module")
def episode():
    return _run("fiducials=true")


def test_the_move_comes_in_the_push(episode):
    pushing = [
        (t, phase) for t, phase in episode["phase_log"] if t <= MOVE_TIME
    ]
    assert pushing[-1][1] == "PUSH", episode["phase_log"]


def test_the_supervisor_sees_the_move_and_pushes_again(episode):
    log = episode["phase_log"]
    after = [phase for t, phase in log if t > MOVE_TIME]
    assert after[0] == "RETREAT", log
    assert "PUSH" in after, log


def test_the_box_is_parked_at_its_true_goal(episode):
    assert episode["outcome"] == "parked in the image", episode["outcome"]
    assert episode["success"], episode["failure_reason"]
    assert episode["final_position_error_m"] < 0.01
    assert abs(episode["final_yaw_error_deg"]) < 2.0
    for kind in ("arm_arm", "arm_table", "arm_box"):
        assert episode["contacts"][kind]["samples"] == 0, episode["contacts"]


def test_without_fiducials_the_episode_ends_camera_moved():
    report = _run("fiducials=false")
    assert report["outcome"] == "camera moved: goal no longer defined"
    end = report["phase_log"][-1]
    assert end[1] == "FAILED" and MOVE_TIME < end[0] < MOVE_TIME + 1.0
    assert report["failure_reason"].startswith("camera moved")
    for kind in ("arm_arm", "arm_table", "arm_box"):
        assert report["contacts"][kind]["samples"] == 0, report["contacts"]
