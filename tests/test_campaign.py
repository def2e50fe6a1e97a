"""``push-servo campaign`` (issue 15): the local pool and Ray give the same
episodes, a re-run resumes, an episode that raises is recorded."""

import csv
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from campaign_fakes import fake_episode, raising_episode

from push_servo.campaign.runner import Progress, run_campaign, run_episode
from push_servo.cli import main

# 2 episodes of 1 s simulated: the build, the first images, the plan.
SHORT = ["--set", "park.max_time=1.0"]
VOLATILE = {"wall_time_s", "realtime_factor", "episode_wall_time_s"}


def _episodes(out):
    return {
        int(p.stem.split("_")[1]): json.loads(p.read_text())
        for p in out.glob("episode_*.json")
    }


def _stable(report):
    return {k: v for k, v in report.items() if k not in VOLATILE}


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign") / "local"
    # One simulation at a time (CI has 2 cores); the pool is still used.
    args = ["campaign", "--episodes", "2", "--jobs", "1", "--out", str(out)]
    assert main([*args, *SHORT]) == 0
    return out


def test_local_campaign_writes_episodes_summary_table_plot(local_run):
    episodes = _episodes(local_run)
    assert sorted(episodes) == [1, 2]
    for seed, report in episodes.items():
        assert report["seed"] == seed and "error" not in report
        assert report["sim_time_s"] == pytest.approx(1.0, abs=0.05)
        assert report["drawn"]["seed"] == seed
        # Not parked in 1 s, but a task that ideal pushers park.
        assert not report["success"] and report["ideal"]["parked"]
    summary = json.loads((local_run / "summary.json").read_text())
    assert summary["episodes"] == 2 and summary["errors"] == 0
    assert summary["ceiling"] == 0
    assert summary["campaign"]["campaign"]["kind"] == "default"
    assert summary["campaign"]["overrides"] == ["park.max_time=1.0"]
    rows = list(csv.DictReader(open(local_run / "episodes.csv")))
    assert [r["seed"] for r in rows] == ["1", "2"]
    assert {"drawn_offset_m", "failure_reason", "error", "wall_time_s"} <= set(
        rows[0]
    )
    assert float(rows[0]["drawn_offset_m"]) == episodes[1]["drawn"]["offset_m"]
    assert (local_run / "campaign.png").stat().st_size > 10_000
    # The resolved base scenario: the campaign is reproducible from it.
    assert "max_time: 1.0" in (local_run / "scenario.yaml").read_text()


def test_ray_campaign_gives_the_local_pool_s_episodes(local_run, tmp_path):
    import ray  # noqa: F401  (the test extra installs it: no skip)

    out = tmp_path / "ray"
    args = ["campaign", "--episodes", "2", "--jobs", "1", "--engine", "ray"]
    assert main([*args, "--out", str(out), *SHORT]) == 0
    ray_episodes, local_episodes = _episodes(out), _episodes(local_run)
    assert sorted(ray_episodes) == [1, 2]
    for seed in (1, 2):
        assert _stable(ray_episodes[seed]) == _stable(local_episodes[seed])


def test_rerun_skips_finished_seeds_and_force_redoes_them(tmp_path, capsys):
    first = run_campaign(
        out=tmp_path, seeds=[1, 2], jobs=2, episode=fake_episode, tty=False
    )
    assert first["seeds_done"] == [1, 2]
    before = _episodes(tmp_path)
    run_campaign(
        out=tmp_path, seeds=[1, 2, 3], jobs=2, episode=fake_episode, tty=False
    )
    after = _episodes(tmp_path)
    assert sorted(after) == [1, 2, 3]
    assert after[1] == before[1] and after[2] == before[2]
    assert "2 of 3 episodes already in" in capsys.readouterr().out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["seeds_done"] == [1, 2, 3]
    run_campaign(
        out=tmp_path,
        seeds=[1, 2, 3],
        jobs=2,
        episode=fake_episode,
        tty=False,
        force=True,
    )
    forced = _episodes(tmp_path)
    assert all(forced[s]["stamp"] != after[s]["stamp"] for s in (1, 2, 3))


def test_an_episode_that_raises_is_recorded_and_the_others_run(tmp_path):
    summary = run_campaign(
        out=tmp_path,
        seeds=[1, 2, 3],
        jobs=2,
        episode=raising_episode,
        tty=False,
    )
    episodes = _episodes(tmp_path)
    assert sorted(episodes) == [1, 2, 3]
    assert "episode 2 fell over" in episodes[2]["error"]
    assert "error" not in episodes[1] and "error" not in episodes[3]
    assert summary["errors"] == 1
    assert summary["error_list"][0]["seed"] == 2
    rows = list(csv.DictReader(open(tmp_path / "episodes.csv")))
    assert "fell over" in rows[1]["error"] and rows[0]["error"] == ""


def test_run_episode_records_its_own_error():
    report = run_episode(
        seed=7, scenario_yaml="box: {mass: -1.0}", overrides=[]
    )
    assert report["seed"] == 7 and report["drawn"] is None
    assert "box.mass" in report["error"] and "Traceback" in report["traceback"]


def test_ray_engine_without_ray_names_the_extra(tmp_path, monkeypatch, capsys):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    status = main(
        ["campaign", "--episodes", "1", "--engine", "ray", "--out", "x"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert "pip install 'push-servo[cluster]'" in err[0]


def test_bad_base_scenario_stops_before_any_episode(tmp_path, capsys):
    out = tmp_path / "c"
    status = main(
        ["campaign", "--episodes", "2", "--out", str(out)]
        + ["--set", "park.k_rho=-1"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "park.k_rho" in err[0], err
    assert not out.exists()


INTERRUPTED = """
import sys
sys.path.insert(0, {tests!r})
from campaign_fakes import slow_episode
from push_servo.campaign.runner import run_campaign
try:
    run_campaign(out={out!r}, seeds=range(1, 6), jobs=2, episode=slow_episode,
                 tty=False)
except KeyboardInterrupt:
    sys.exit(130)
"""


def _sigint_as_in_a_terminal() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_interrupted(out: Path, *, episodes: int) -> subprocess.Popen:
    """The INTERRUPTED driver in its own session, once ``episodes`` are
    written."""
    script = INTERRUPTED.format(tests=str(Path(__file__).parent), out=str(out))
    driver = subprocess.Popen(
        [sys.executable, "-c", script],
        start_new_session=True,
        # As from a terminal, whatever pytest was started from: a
        # background job (``cmd &``, nohup) inherits SIGINT ignored.
        preexec_fn=_sigint_as_in_a_terminal,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while len(list(out.glob("episode_*.json"))) < episodes:
        assert time.monotonic() < deadline and driver.poll() is None
        time.sleep(0.2)
    return driver


def test_ctrl_c_stops_cleanly_and_keeps_finished_episodes(tmp_path):
    out = tmp_path / "c"
    driver = _start_interrupted(out, episodes=2)
    time.sleep(0.5)
    # What a terminal's Ctrl-C does: SIGINT to the whole process group.
    os.killpg(driver.pid, signal.SIGINT)
    _, stderr = driver.communicate(timeout=60)
    assert driver.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "run the same command to resume" in stderr
    assert sorted(_episodes(out)) == [1, 2]
    assert not list(out.glob("*.tmp"))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seeds_done"] == [1, 2]
    assert summary["campaign"]["interrupted"] is True
    # No worker is left running (a zombie, exited but not reaped by a
    # container's init, does not count).
    time.sleep(1.0)
    assert live_processes_in_group(driver.pid) == []


def test_sigterm_stops_the_workers_too(tmp_path):
    out = tmp_path / "t"
    driver = _start_interrupted(out, episodes=1)
    # What kill or pkill does: SIGTERM to the driver alone.
    os.kill(driver.pid, signal.SIGTERM)
    _, stderr = driver.communicate(timeout=60)
    assert driver.returncode == 130, stderr
    assert "Traceback" not in stderr
    time.sleep(1.0)
    assert live_processes_in_group(driver.pid) == []


def live_processes_in_group(pgid: int) -> list[int]:
    live = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        state, group = fields[0], int(fields[2])
        if group == pgid and state != "Z":
            live.append(int(stat.parent.name))
    return live


def test_benchmark_script_is_a_thin_call_of_the_command():
    path = Path(__file__).parents[1] / "benchmarks" / "park_campaign.py"
    spec = importlib.util.spec_from_file_location("park_campaign", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.campaign_argv(["--jobs", "2", "--out", "d"]) == [
        "campaign",
        "--set",
        "park.max_time=60",
        "--jobs",
        "2",
        "--out",
        "d",
        "--episodes",
        "20",
    ]


def test_progress_is_a_bar_on_a_terminal_else_a_line_per_episode(capsys):
    reports = [fake_episode(seed=1, scenario_yaml="", overrides=[])]
    reports.append({"seed": 2, "drawn": None, "error": "RuntimeError: x"})
    bar = Progress(total=2, tty=True)
    for report in reports:
        bar.update(report)
    bar.close()
    captured = capsys.readouterr()
    assert "2/2" in captured.err and "ok=1" in captured.err
    assert "errors=1" in captured.err and captured.out == ""
    lines = Progress(total=2, tty=False)
    for report in reports:
        lines.update(report)
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("[1/2] seed 1: ok") and len(out) == 2
    assert out[1].startswith("[2/2] seed 2: ERROR RuntimeError: x")
