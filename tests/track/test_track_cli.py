"""``push-servo track`` writes the recording, the plots and the report."""

import json
import subprocess
import sys

import cv2


def test_track_command_writes_recording_plots_and_report(tmp_path):
    report = tmp_path / "report.json"
    plots = tmp_path / "plots"
    html = tmp_path / "track.html"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "push_servo.cli",
            "track",
            "--set",
            "track.synthetic_features=true",
            "--duration",
            "2.5",
            "--record",
            str(html),
            "--plots",
            str(plots),
            "--report",
            str(report),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(report.read_text())
    assert data["scenario"]["duration_s"] == 2.5
    assert data["scenario"]["head_changes_s"] == []  # moves come later
    (window,) = data["windows"]
    assert (window["start"], window["stop"]) == (2.0, 2.5)
    assert window["task_rms_mm"] < 5.0
    assert data["realtime_factor"] > 0.0
    assert data["torque"]["within_limits"]
    assert len(data["joint_speed"]["ratio"]) == 7
    for name in [
        "fig3.png",
        "fig3a_task_error.png",
        "fig3b_visual_error.png",
        "fig3c_head_pose.png",
        "fig3d_trajectory.png",
    ]:
        image = cv2.imread(str(plots / name))
        assert image is not None and image.shape[0] > 300, name
    assert "meshcat" in html.read_text()[:100000].lower()
    assert html.stat().st_size > 100_000


def test_track_bad_override_exits_2():
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "push_servo.cli",
            "track",
            "--set",
            "track.speed=3",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert "speed" in result.stderr and "Traceback" not in result.stderr
