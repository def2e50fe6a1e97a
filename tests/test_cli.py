"""The command line: clear errors for bad input, and a recording that
headless Chromium renders."""

import json
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest


def push_servo(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "push_servo.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


def test_unknown_scenario_key_exits_2_naming_it():
    result = push_servo("scene", "--set", "box.colour=red", "--duration", "0")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "colour" in lines[0], result.stderr


def test_bad_value_type_exits_2():
    result = push_servo("scene", "--set", "box.mass=heavy", "--duration", "0")
    assert result.returncode == 2
    assert "heavy" in result.stderr and "Traceback" not in result.stderr


def test_value_outside_its_choices_exits_2_naming_it():
    result = push_servo(
        "park", "--set", "park.omega_lever=sideways", "--duration", "0"
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "park.omega_lever" in lines[0], result.stderr
    assert "sideways" in lines[0]


def test_missing_scenario_file_exits_2_naming_it(tmp_path):
    missing = tmp_path / "no_such_scenario.yaml"
    result = push_servo("scene", "--scenario", str(missing))
    assert result.returncode == 2
    assert "no_such_scenario.yaml" in result.stderr
    assert "Traceback" not in result.stderr


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("headless Chromium is needed (apt-get install chromium)")


def screenshot(*, html, png, tmp_path):
    subprocess.run(
        [
            chromium(),
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'chromium-profile'}",
            "--window-size=800,600",
            "--virtual-time-budget=10000",
            f"--screenshot={png}",
            html.as_uri(),
        ],
        capture_output=True,
        timeout=180,
        check=True,
    )
    return cv2.cvtColor(cv2.imread(str(png)), cv2.COLOR_BGR2RGB)


def test_recording_renders_in_headless_chromium(tmp_path):
    html = tmp_path / "scene.html"
    result = push_servo(
        "scene",
        "--duration",
        "0.2",
        "--record",
        str(html),
        "--snapshot",
        str(tmp_path / "snap"),
    )
    assert result.returncode == 0, result.stderr
    assert str(html) in result.stdout
    assert html.stat().st_size > 100_000
    for name in ("left.png", "right.png", "diagram.dot"):
        assert (tmp_path / "snap" / name).is_file()
    rgb = screenshot(html=html, png=tmp_path / "shot.png", tmp_path=tmp_path)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).astype(int)
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    # The iiwa's orange links and the box's yellow top are on screen.
    orange = ((h >= 5) & (h <= 18) & (s > 150) & (v > 100)).sum()
    yellow = ((h >= 20) & (h <= 35) & (s > 80) & (v > 150)).sum()
    assert orange > 500, f"no iiwa in the screenshot ({orange} px)"
    assert yellow > 200, f"no box in the screenshot ({yellow} px)"
    assert np.std(rgb) > 10, "blank screenshot"


def test_kinematic_writes_report_and_plots(tmp_path):
    result = push_servo(
        "kinematic",
        "--plots",
        str(tmp_path / "plots"),
        "--report",
        str(tmp_path / "report.json"),
    )
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["summary"]["final_rho_m"] < 1e-3
    assert len(list((tmp_path / "plots").glob("*.png"))) == 4


def test_impossible_goal_exits_2_naming_it():
    result = push_servo(
        "park", "--set", "box.goal=[3.0, 0.0, 0.0]", "--duration", "0.1"
    )
    assert result.returncode == 2
    assert "goal" in result.stderr and "Traceback" not in result.stderr
