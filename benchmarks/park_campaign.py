"""The seeded parking campaign (issue 5): N random scenarios, in parallel.

    python benchmarks/park_campaign.py --episodes 20 --jobs 2 --out DIR \
        [--set park.max_pushes=2 ...]

Each episode is drawn by ``push_servo.park.campaign.campaign_scenario``
from its seed and run to the end (at most 60 s simulated). DIR receives
one JSON report per episode, ``summary.json`` (success rate, error and time
distributions, failure reasons) and ``campaign.png``. ``--set`` overrides
the base scenario (the default one) as ``push-servo park --set`` does,
before each episode's draw.
"""

import argparse
import dataclasses as dc
import json
import multiprocessing
import sys
import time
from pathlib import Path

import numpy as np

MAX_TIME_S = 60.0


def _base_scenario(overrides: list[str]):
    """``Scenario()`` with the ``--set`` overrides (ConfigError if bad)."""
    from push_servo.config_io import load_config
    from push_servo.scene.scenario import Scenario, check_scenario

    base = load_config(schema=Scenario, overrides=overrides)
    check_scenario(scenario=base)
    return base


def _episode(job: tuple[int, list[str]]) -> dict:
    from push_servo.park.campaign import campaign_scenario, failure_reason
    from push_servo.park.episode import run_park_episode

    seed, overrides = job
    base = _base_scenario(overrides)
    base.park = dc.replace(base.park, max_time=MAX_TIME_S)
    scenario, drawn = campaign_scenario(seed=seed, base=base)
    try:
        report = run_park_episode(scenario=scenario, stream=None).report
    except Exception as e:  # Reported, so that one error does not end all.
        return {"drawn": drawn, "error": f"{type(e).__name__}: {e}"}
    report["drawn"] = drawn
    report["failure_reason"] = failure_reason(report)
    return report


def _percentiles(values):
    values = np.asarray([v for v in values if v is not None], float)
    if values.size == 0:
        return None
    q = np.percentile(values, [0, 50, 90, 100])
    return dict(zip(("min", "median", "p90", "max"), q.tolist(), strict=True))


def summarize(reports: list[dict]) -> dict:
    ok = [r for r in reports if r["success"]]
    return {
        "episodes": len(reports),
        "successes": len(ok),
        "success_rate": len(ok) / max(1, len(reports)),
        "position_error_m": _percentiles(
            [r["final_position_error_m"] for r in reports]
        ),
        "abs_yaw_error_deg": _percentiles(
            [abs(r["final_yaw_error_deg"]) for r in reports]
        ),
        "time_to_converge_s": _percentiles(
            [r["time_to_converge_s"] for r in ok]
        ),
        "max_box_tilt_deg": _percentiles(
            [r["max_box_tilt_deg"] for r in reports]
        ),
        "realtime_factor": _percentiles(
            [r["realtime_factor"] for r in reports]
        ),
        "failures": [
            {
                "seed": r["drawn"]["seed"],
                "offset_m": r["drawn"]["offset_m"],
                "yaw_offset_deg": r["drawn"]["yaw_offset_deg"],
                "position_error_m": r["final_position_error_m"],
                "yaw_error_deg": r["final_yaw_error_deg"],
                "reason": r["failure_reason"],
                "planner_predicted_failure": not r["plan_prediction"][
                    "converges"
                ],
            }
            for r in reports
            if not r["success"]
        ],
    }


def plot(reports: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.5))
    for r in reports:
        d = r["drawn"]
        color = "tab:green" if r["success"] else "tab:red"
        marker = "o" if r["plan_prediction"]["converges"] else "x"
        a.scatter(d["offset_m"], d["yaw_offset_deg"], c=color, marker=marker)
        b.scatter(
            r["final_position_error_m"] * 1000,
            abs(r["final_yaw_error_deg"]),
            c=color,
            marker=marker,
        )
    a.set_xlabel("start offset (m)")
    a.set_ylabel("start yaw offset (deg)")
    a.set_title("start (green: parked; x: planner predicted failure)")
    b.axvline(10, color="k", lw=0.8)
    b.axhline(2, color="k", lw=0.8)
    b.set_xscale("log")
    b.set_yscale("log")
    b.set_xlabel("final position error (mm)")
    b.set_ylabel("final |yaw error| (deg)")
    b.set_title("final errors (success: below 10 mm and 2 deg)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="campaign")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field of every episode (repeatable)",
    )
    parser.add_argument(
        "--summarize",
        action="store_true",
        help="only summarize the episode reports already in --out",
    )
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.summarize:
        reports = [
            json.loads(p.read_text())
            for p in sorted(out.glob("episode_*.json"))
        ]
        return write_summary(reports, out=out, wall=None)
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    from push_servo.config_io import ConfigError

    try:
        _base_scenario(args.set)
    except ConfigError as e:
        print(f"park_campaign: {e}", file=sys.stderr)
        return 2
    jobs = [(seed, list(args.set)) for seed in seeds]
    reports = []
    start = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(args.jobs) as pool:
        for report in pool.imap_unordered(_episode, jobs):
            seed = report["drawn"]["seed"]
            (out / f"episode_{seed:03d}.json").write_text(
                json.dumps(report, indent=2)
            )
            if "error" in report:
                print(f"seed {seed}: ERROR {report['error']}", flush=True)
                continue
            reports.append(report)
            print(
                f"[{len(reports)}/{args.episodes}] seed {seed}: "
                f"{'ok  ' if report['success'] else 'FAIL'} "
                f"{report['final_position_error_m'] * 1000:6.1f} mm "
                f"{report['final_yaw_error_deg']:6.2f} deg "
                f"({report['sim_time_s']:.1f} s sim, "
                f"{time.perf_counter() - start:.0f} s wall) "
                f"{report['failure_reason'] or ''}",
                flush=True,
            )
    return write_summary(reports, out=out, wall=time.perf_counter() - start)


def write_summary(reports, *, out: Path, wall) -> int:
    from push_servo.park.campaign import failure_reason

    reports = sorted(
        (r for r in reports if "error" not in r),
        key=lambda r: r["drawn"]["seed"],
    )
    for r in reports:
        r["failure_reason"] = failure_reason(r)
    summary = summarize(reports)
    summary["wall_time_s"] = wall
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    plot(reports, out / "campaign.png")
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
