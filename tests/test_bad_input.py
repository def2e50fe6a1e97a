"""Every bad input is one line on stderr naming the key, exit status 2, no
traceback (issue 15). Run in-process (``push_servo.cli.main``), plus two
real subprocesses."""

import subprocess
import sys

import pytest

import push_servo.jobs.scene_job as scene_job
from push_servo.cli import main

# (overrides, the key the message must name)
BAD = [
    (["box.mass=-1"], "box.mass"),
    (["box.mass=0"], "box.mass"),
    (["box.mass=heavy"], "box.mass"),
    (["box.mass=.nan"], "box.mass"),
    (["box.mass=.inf"], "box.mass"),
    (["box.size=[0.4, 0.3]"], "box.size"),
    (["box.size=[0.4, 0.3, -0.1]"], "box.size"),
    (["box.size=[.nan, 0.3, 0.15]"], "box.size[0]"),
    (["box.start=[0.5, 0.0]"], "box.start"),
    (["box.goal=[1, 2, 3, 4]"], "box.goal"),
    (["box.mu_table=0"], "box.mu_table"),
    (["box.mu_fingertip=-0.5"], "box.mu_fingertip"),
    (["box=3"], "box"),
    (["box.colour=red"], "box.colour"),
    (["stereo_head.camera.width=0"], "stereo_head.camera.width"),
    (["stereo_head.camera.height=-480"], "stereo_head.camera.height"),
    (["stereo_head.camera.width=6.5"], "stereo_head.camera.width"),
    (["stereo_head.camera.fps=0"], "stereo_head.camera.fps"),
    (["stereo_head.focal_px=-5"], "stereo_head.focal_px"),
    (["stereo_head.camera.center_x=-5"], "stereo_head.camera.center_x"),
    (["stereo_head.camera.z_near=-1"], "stereo_head.camera"),
    (["stereo_head.camera.clipping_far=0.01"], "camera.clipping_far"),
    (["stereo_head.camera.colour=1"], "stereo_head.camera.colour"),
    (["stereo_head.baseline=0"], "stereo_head.baseline"),
    (["stereo_head.position=[1, 2]"], "stereo_head.position"),
    (["stereo_head.moves=[{time: 3}, {time: 1}]"], "stereo_head.moves[1].time"),
    (["stereo_head.moves=[{time: 9}]"], "stereo_head.moves[0].time"),
    (["stereo_head.moves=[{time: 1, spin: 2}]"], "stereo_head.moves"),
    (
        [
            "stereo_head.zooms=[{time: 1, duration: 2, focal_scale: 0.9},"
            " {time: 2, duration: 1, focal_scale: 1.0}]"
        ],
        "stereo_head.zooms[1].time",
    ),
    (
        ["stereo_head.zooms=[{time: 1, duration: 1, focal_scale: 0}]"],
        "stereo_head.zooms[0].focal_scale",
    ),
    (["park.k_rho=-1"], "park.k_rho"),
    (["park.k_alpha=0.5"], "park.k_alpha"),
    (["park.k_alpha=3"], "park.k_alpha"),
    (["park.k_phi=.inf"], "park.k_phi"),
    (["park.max_time=0"], "park.max_time"),
    (["occluder.start=2", "occluder.stop=1"], "occluder.stop"),
    (["occluder.size=[0.5]"], "occluder.size"),
    (["perception.mode=raytraced"], "perception.mode"),
    (["perception.pixel_noise_px=-0.1"], "perception.pixel_noise_px"),
    (["perception.pixel_noise_px=.nan"], "perception.pixel_noise_px"),
    (["duration=-3"], "duration"),
    (["duration=0"], "duration"),
    (["seed=1.5"], "seed"),
    (["seed=-1"], "seed"),
    (["arms=[]"], "arms"),
    (["arms=[{name: a, q0: [0, 0, 0]}]"], "arms[0].q0"),
    (["recording.publish_period=0"], "recording.publish_period"),
    (["controller.torque_period=-0.002"], "controller.torque_period"),
    (["controller.rotation_window=1"], "controller.rotation_window"),
    (["controller.rig_error=1.5"], "controller.rig_error"),
    (["track.radius=0"], "track.radius"),
    (["plant_config.time_step=-0.001"], "plant_config.time_step"),
    (["plant_config.contact_model=magic"], "plant_config.contact_model"),
    (
        ["simulator_config.integration_scheme=magic"],
        "simulator_config.integration_scheme",
    ),
    (["campaign.kind=uniform"], "campaign.kind"),
    (["campaign.offset_m=[0.3, 0.1]"], "campaign.offset_m"),
    (["box.size=[0.4,"], "box.size"),
    (["box.mass={a: 1"], "box.mass"),
    (["box.mass"], "box.mass"),
]


def run_in_process(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.err.strip().splitlines()


@pytest.mark.parametrize(
    "overrides, key", BAD, ids=[" ".join(o) for o, _ in BAD]
)
def test_bad_override_is_one_line_naming_the_key(overrides, key, capsys):
    argv = ["scene", "--duration", "0"]
    for item in overrides:
        argv += ["--set", item]
    status, err = run_in_process(argv, capsys)
    assert status == 2, err
    assert len(err) == 1, err
    assert key in err[0], err
    assert "Traceback" not in err[0]


def test_there_are_at_least_30_cases():
    assert len(BAD) >= 30


def test_negative_duration_flag_is_refused(capsys):
    status, err = run_in_process(["scene", "--duration", "-1"], capsys)
    assert status == 2 and len(err) == 1 and "--duration" in err[0], err


def test_bad_yaml_file_names_the_file_and_line(tmp_path, capsys):
    path = tmp_path / "broken.yaml"
    path.write_text("box:\n  mass: [1,\n")
    status, err = run_in_process(["scene", "--scenario", str(path)], capsys)
    assert status == 2 and len(err) == 1, err
    assert "broken.yaml" in err[0] and "line" in err[0], err


def test_unknown_key_in_a_file_names_the_file(tmp_path, capsys):
    path = tmp_path / "odd.yaml"
    path.write_text("box:\n  colour: red\n")
    status, err = run_in_process(["scene", "--scenario", str(path)], capsys)
    assert status == 2 and len(err) == 1, err
    assert "odd.yaml" in err[0] and "colour" in err[0], err


def _explode(args):
    raise RuntimeError("deep down\nsecond line of Drake's message")


def test_error_from_deeper_down_is_one_line(monkeypatch, capsys):
    monkeypatch.setattr(scene_job, "run", _explode)
    status, err = run_in_process(["scene"], capsys)
    assert status == 1 and len(err) == 1, err
    assert "RuntimeError: deep down second line" in err[0]
    assert "--debug" in err[0]


def test_debug_shows_the_traceback(monkeypatch, capsys):
    monkeypatch.setattr(scene_job, "run", _explode)
    status, err = run_in_process(["scene", "--debug"], capsys)
    assert status == 1 and "Traceback (most recent call last):" in err, err


def cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "push_servo.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize(
    "override, key",
    [("box.mass=-1", "box.mass"), ("stereo_head.focal_px=-5", "focal_px")],
)
def test_bad_override_in_a_real_process(override, key):
    result = cli("park", "--set", override, "--duration", "0")
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and key in lines[0], result.stderr
