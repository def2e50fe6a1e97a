"""A campaign's outputs: ``summary.json``, ``episodes.csv``, ``campaign.png``.

Episodes that raised are counted (``errors``) and listed, and left out of
the error and time distributions and of the plot. Episodes not parked
that even ideal pushers cannot park (``park.ceiling``, the report's
``ideal``) are counted apart (``ceiling``), and ``feasible_success_rate``
leaves them out.
"""

import csv
import json
from pathlib import Path

import numpy as np

# episodes.csv: these columns first, then the drawn values (drawn_*).
OUTCOME_COLUMNS = (
    "seed",
    "success",
    "final_position_error_m",
    "final_yaw_error_deg",
    "max_box_tilt_deg",
    "time_to_converge_s",
    "final_phase",
    "plan_status",
    "predicted_to_converge",
    "failure_reason",
    "ideal_parked",
    "ideal_reason",
    "error",
    "sim_time_s",
    "wall_time_s",
)


def _percentiles(values):
    values = np.asarray([v for v in values if v is not None], float)
    if values.size == 0:
        return None
    q = np.percentile(values, [0, 50, 90, 100])
    return dict(zip(("min", "median", "p90", "max"), q.tolist(), strict=True))


def summarize(reports: list[dict]) -> dict:
    """Success rate, error and time distributions, failures and errors."""
    errors = [r for r in reports if "error" in r]
    ran = [r for r in reports if "error" not in r]
    ok = [r for r in ran if r["success"]]
    ceiling = [r["seed"] for r in ran if in_ceiling(r)]
    return {
        "episodes": len(reports),
        "seeds_done": [r["seed"] for r in reports],
        "successes": len(ok),
        "success_rate": len(ok) / max(1, len(reports)),
        "ceiling": len(ceiling),
        "ceiling_seeds": ceiling,
        "feasible_success_rate": len(ok) / max(1, len(reports) - len(ceiling)),
        "errors": len(errors),
        "position_error_m": _percentiles(
            [r["final_position_error_m"] for r in ran]
        ),
        "abs_yaw_error_deg": _percentiles(
            [abs(r["final_yaw_error_deg"]) for r in ran]
        ),
        "time_to_converge_s": _percentiles(
            [r["time_to_converge_s"] for r in ok]
        ),
        "max_box_tilt_deg": _percentiles([r["max_box_tilt_deg"] for r in ran]),
        "realtime_factor": _percentiles([r["realtime_factor"] for r in ran]),
        "episode_wall_time_s": _percentiles(
            [r.get("episode_wall_time_s") for r in reports]
        ),
        "failures": [
            {
                "seed": r["seed"],
                "offset_m": (r["drawn"] or {}).get("offset_m"),
                "yaw_offset_deg": (r["drawn"] or {}).get("yaw_offset_deg"),
                "position_error_m": r["final_position_error_m"],
                "yaw_error_deg": r["final_yaw_error_deg"],
                "reason": r["failure_reason"],
                "planner_predicted_failure": not r["plan_prediction"][
                    "converges"
                ],
                "ceiling": (r.get("ideal") or {}).get("reason")
                if in_ceiling(r)
                else None,
            }
            for r in ran
            if not r["success"]
        ],
        "error_list": [
            {"seed": r["seed"], "error": r["error"]} for r in errors
        ],
    }


def in_ceiling(report: dict) -> bool:
    """Whether even ideal pushers cannot park the episode's task."""
    ideal = report.get("ideal")
    return bool(ideal) and not ideal["parked"]


def _flat(prefix: str, value) -> dict:
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(_flat(f"{prefix}_{k}", v))
        return out
    if isinstance(value, list | tuple):
        out = {}
        for i, v in enumerate(value):
            out.update(_flat(f"{prefix}_{i}", v))
        return out
    return {prefix: value}


def episode_row(report: dict) -> dict:
    """One row of ``episodes.csv``: seed, outcome, error, draw, wall time."""
    prediction = report.get("plan_prediction") or {}
    row = {
        "seed": report["seed"],
        "success": report.get("success"),
        "final_position_error_m": report.get("final_position_error_m"),
        "final_yaw_error_deg": report.get("final_yaw_error_deg"),
        "max_box_tilt_deg": report.get("max_box_tilt_deg"),
        "time_to_converge_s": report.get("time_to_converge_s"),
        "final_phase": report.get("final_phase"),
        "plan_status": report.get("plan_status"),
        "predicted_to_converge": prediction.get("converges"),
        "failure_reason": report.get("failure_reason"),
        "ideal_parked": (report.get("ideal") or {}).get("parked"),
        "ideal_reason": (report.get("ideal") or {}).get("reason"),
        "error": report.get("error"),
        "sim_time_s": report.get("sim_time_s"),
        "wall_time_s": report.get("episode_wall_time_s"),
    }
    drawn = dict(report.get("drawn") or {})
    drawn.pop("seed", None)
    row.update(_flat("drawn", drawn))
    return row


def write_csv(*, reports: list[dict], path: Path) -> Path:
    rows = [episode_row(r) for r in reports]
    columns = list(OUTCOME_COLUMNS)
    for row in rows:
        columns += [k for k in row if k not in columns]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return path


def plot(*, reports: list[dict], path: Path) -> Path:
    """Start offsets and final errors, green parked, x predicted to fail."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.5))
    for r in reports:
        if "error" in r:
            continue
        d = r["drawn"]
        color = "tab:green" if r["success"] else "tab:red"
        marker = "o" if r["plan_prediction"]["converges"] else "x"
        a.scatter(d["offset_m"], d["yaw_offset_deg"], c=color, marker=marker)
        b.scatter(
            max(r["final_position_error_m"] * 1000, 1e-3),
            max(abs(r["final_yaw_error_deg"]), 1e-4),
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
    return path


def write_outputs(*, out: Path, reports: list[dict], info: dict) -> dict:
    """Writes summary.json, episodes.csv and campaign.png; returns the
    summary (with ``info``: how the campaign was run)."""
    out = Path(out)
    reports = sorted(reports, key=lambda r: r["seed"])
    summary = {"campaign": info, **summarize(reports)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    write_csv(reports=reports, path=out / "episodes.csv")
    plot(reports=reports, path=out / "campaign.png")
    return summary
