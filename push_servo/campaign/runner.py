"""Runs a seeded parking campaign on a local process pool or a Ray cluster.

Each episode is ``run_episode(seed=..., scenario_file=..., overrides=...)``:
the worker loads the base scenario (the file and ``--set`` overrides, as
``push-servo park`` does), draws the episode's scenario from its seed by
``scenario.campaign`` (``push_servo.park.campaign``), runs it and returns
its report, or the error it raised. The driver writes each report to
``DIR/episode_SEED.json`` as soon as it arrives, so that an interrupted
campaign loses no finished episode and a re-run skips them.
"""

import dataclasses as dc
import json
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path

from push_servo.config_io import ConfigError

CLUSTER_EXTRA = "pip install 'push-servo[cluster]'"


def load_base(*, scenario_yaml: str, overrides: list[str]):
    """The campaign's base scenario from YAML text and overrides, checked
    (ConfigError naming the key if bad)."""
    from push_servo.config_io import load_config
    from push_servo.scene.scenario import Scenario, check_scenario

    base = load_config(schema=Scenario, data=scenario_yaml, overrides=overrides)
    check_scenario(scenario=base, run_key="park.max_time")
    return base


def run_episode(*, seed: int, scenario_yaml: str, overrides: list[str]) -> dict:
    """One episode's report (with ``drawn``, ``failure_reason``, ``ideal``
    (``park.ceiling.ideal_report`` of an episode not parked, else None)
    and ``episode_wall_time_s``), or ``{"seed", "error", "traceback"}`` if it
    raised. The scenario travels as YAML text, so that a Ray worker on
    another machine needs no file of the driver's."""
    start = time.perf_counter()
    drawn = None
    try:
        from push_servo.park.campaign import campaign_scenario, failure_reason
        from push_servo.park.ceiling import ideal_report
        from push_servo.park.episode import run_park_episode

        base = load_base(scenario_yaml=scenario_yaml, overrides=overrides)
        scenario, drawn = campaign_scenario(seed=seed, base=base)
        report = run_park_episode(scenario=scenario, stream=None).report
        report["failure_reason"] = failure_reason(report)
        # Whether ideal pushers could park it (the kinematic ceiling),
        # asked of the episodes the loop did not park.
        report["ideal"] = (
            None if report["success"] else ideal_report(scenario=scenario)
        )
    except Exception as e:  # Recorded; the other episodes go on.
        report = {
            "error": f"{type(e).__name__}: {' '.join(str(e).split())}",
            "traceback": traceback.format_exc(),
        }
    report["seed"] = int(seed)
    report["drawn"] = drawn
    report["episode_wall_time_s"] = time.perf_counter() - start
    return report


def episode_path(*, out: Path, seed: int) -> Path:
    return Path(out) / f"episode_{seed}.json"


def write_episode(*, out: Path, report: dict) -> Path:
    """Writes the report atomically (a Ctrl-C leaves no half file)."""
    path = episode_path(out=out, seed=report["seed"])
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(report, indent=2))
    os.replace(tmp, path)
    return path


def read_episodes(*, out: Path, seeds) -> list[dict]:
    """The reports in ``out`` of the given seeds, in seed order."""
    reports = []
    for seed in seeds:
        path = episode_path(out=out, seed=seed)
        if path.is_file():
            reports.append(json.loads(path.read_text()))
    return reports


@dc.dataclass
class Progress:
    """A tqdm bar on a terminal, else one line per episode (stdout)."""

    total: int
    done_before: int = 0
    tty: bool | None = None
    successes: int = 0
    failures: int = 0
    errors: int = 0

    def __post_init__(self):
        if self.tty is None:
            self.tty = sys.stderr.isatty()
        self._bar = None
        self._start = time.perf_counter()
        self._count = 0
        if self.tty:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total, unit="episode", dynamic_ncols=True
            )

    def update(self, report: dict) -> None:
        self._count += 1
        if "error" in report:
            self.errors += 1
        elif report["success"]:
            self.successes += 1
        else:
            self.failures += 1
        if self._bar is not None:
            self._bar.set_postfix(
                ok=self.successes, failed=self.failures, errors=self.errors
            )
            self._bar.update(1)
            return
        print(
            f"[{self._count}/{self.total}] {episode_line(report)} "
            f"({time.perf_counter() - self._start:.0f} s)",
            flush=True,
        )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def episode_line(report: dict) -> str:
    seed = report["seed"]
    if "error" in report:
        return f"seed {seed}: ERROR {report['error']}"
    return (
        f"seed {seed}: {'ok  ' if report['success'] else 'FAIL'} "
        f"{report['final_position_error_m'] * 1000:6.1f} mm "
        f"{report['final_yaw_error_deg']:6.2f} deg "
        f"({report['sim_time_s']:.1f} s sim, "
        f"{report['episode_wall_time_s']:.0f} s wall) "
        f"{report['failure_reason'] or ''}{_ceiling_note(report)}"
    ).rstrip()


def _ceiling_note(report: dict) -> str:
    from push_servo.campaign.outputs import in_ceiling

    if not in_ceiling(report):
        return ""
    return f" [ceiling: {report['ideal']['reason']}]"


def _ignore_sigint():
    # Ctrl-C reaches the whole process group: the driver alone handles it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _failed(seed: int, error: BaseException) -> dict:
    """The record of an episode whose task itself failed (a worker that
    died, an error outside ``run_episode``)."""
    return {
        "seed": int(seed),
        "drawn": None,
        "error": f"{type(error).__name__}: {' '.join(str(error).split())}",
    }


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _run_local(*, calls, jobs: int, episode: Callable, on_report) -> None:
    # A SIGTERM (kill, pkill) stops the campaign as Ctrl-C does, so that
    # the workers are stopped too rather than left running without it.
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if main else None
    try:
        _run_pool(calls=calls, jobs=jobs, episode=episode, on_report=on_report)
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)


def _run_pool(*, calls, jobs: int, episode: Callable, on_report) -> None:
    executor = ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=get_context("spawn"),
        initializer=_ignore_sigint,
    )
    seeds = {executor.submit(episode, **kw): kw["seed"] for kw in calls}
    pending = set(seeds)
    try:
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                error = future.exception()
                if error is None:
                    on_report(future.result())
                else:
                    on_report(_failed(seeds[future], error))
    except BaseException:
        for future in pending:
            future.cancel()
        # Our own workers, by their process ids: a running episode is lost.
        for process in list((executor._processes or {}).values()):
            process.terminate()
        executor.shutdown(wait=True, cancel_futures=True)
        raise
    executor.shutdown(wait=True)


def import_ray():
    try:
        import ray
    except ImportError:
        raise ConfigError(f"--engine ray needs Ray: {CLUSTER_EXTRA}") from None
    return ray


def _run_ray(
    *, calls, jobs: int, episode: Callable, on_report, address: str | None
) -> None:
    ray = import_ray()
    options = dict(
        include_dashboard=False, log_to_driver=False, ignore_reinit_error=True
    )
    if address:
        ray.init(address=address, **options)
    else:
        ray.init(num_cpus=jobs, **options)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(_ray_episode)
        seeds = {task.remote(episode, kw): kw["seed"] for kw in calls}
        pending = list(seeds)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    try:
                        report = ray.get(ref)
                    except Exception as e:  # The task failed: recorded.
                        report = _failed(seeds[ref], e)
                    on_report(report)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        ray.shutdown()


def _ray_episode(episode, kwargs):
    return episode(**kwargs)


def run_campaign(
    *,
    out: str | Path,
    seeds,
    scenario_file: str | None = None,
    overrides: list[str] | None = None,
    engine: str = "local",
    jobs: int | None = None,
    ray_address: str | None = None,
    force: bool = False,
    tty: bool | None = None,
    episode: Callable = run_episode,
) -> dict:
    """Runs the episodes of ``seeds`` not yet in ``out`` (all with
    ``force``) and writes the summary, table and plot of all of them.

    Returns the summary (``summary.json``). A KeyboardInterrupt is
    re-raised after the finished episodes' outputs are written.
    """
    from pydrake.common.yaml import yaml_dump_typed

    from push_servo.campaign.outputs import write_outputs
    from push_servo.scene.scenario import DEFAULT_SCENARIO

    out = Path(out)
    seeds = [int(s) for s in seeds]
    overrides = list(overrides or [])
    jobs = jobs or os.cpu_count() or 1
    if jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1 (got {jobs})")
    if engine not in ("local", "ray"):
        raise ConfigError(f"--engine: {engine!r} is not one of local, ray")
    if engine == "ray":
        import_ray()
    # The base scenario is checked once here, before any worker starts.
    path = Path(scenario_file or DEFAULT_SCENARIO)
    if not path.is_file():
        raise ConfigError(f"scenario file not found: {path}")
    scenario_yaml = path.read_text()
    base = load_base(scenario_yaml=scenario_yaml, overrides=overrides)
    out.mkdir(parents=True, exist_ok=True)
    # Every field of the base scenario, campaign distribution included: the
    # campaign is reproducible from this file and its seeds.
    (out / "scenario.yaml").write_text(yaml_dump_typed(base))
    todo = [
        s for s in seeds if force or not episode_path(out=out, seed=s).is_file()
    ]
    skipped = len(seeds) - len(todo)
    if skipped:
        print(
            f"{skipped} of {len(seeds)} episodes already in {out}; running "
            f"{len(todo)} (--force to redo them)",
            flush=True,
        )
    progress = Progress(total=len(todo), tty=tty)

    def on_report(report: dict) -> None:
        write_episode(out=out, report=report)
        progress.update(report)

    calls = [
        dict(seed=s, scenario_yaml=scenario_yaml, overrides=overrides)
        for s in todo
    ]
    start = time.perf_counter()
    info = {
        "scenario_file": str(path),
        "overrides": overrides,
        "first_seed": seeds[0] if seeds else None,
        "episodes": len(seeds),
        "engine": engine,
        "jobs": jobs,
        "campaign": dc.asdict(base.campaign),
    }
    interrupted = False
    try:
        if todo and engine == "local":
            _run_local(
                calls=calls, jobs=jobs, episode=episode, on_report=on_report
            )
        elif todo:
            _run_ray(
                calls=calls,
                jobs=jobs,
                episode=episode,
                on_report=on_report,
                address=ray_address,
            )
    except KeyboardInterrupt:
        interrupted = True
    finally:
        progress.close()
    info["wall_time_s"] = time.perf_counter() - start
    info["interrupted"] = interrupted
    summary = write_outputs(
        out=out, reports=read_episodes(out=out, seeds=seeds), info=info
    )
    if interrupted:
        print(
            f"interrupted: {len(summary['seeds_done'])} of {len(seeds)} "
            f"episodes are in {out}; run the same command to resume",
            file=sys.stderr,
            flush=True,
        )
        raise KeyboardInterrupt
    return summary
