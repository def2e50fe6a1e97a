"""Compares two campaign directories seed by seed (a behaviour-kept check).

    python benchmarks/compare_campaigns.py docs/campaign/episodes_270174e DIR

Prints a Markdown table of each seed's outcome, final position and yaw
errors and simulated time in both, and how many are identical to the last
digit. The simulation is deterministic, so a change that keeps behaviour
gives identical figures. ``docs/campaign/episodes_270174e`` holds the
seeded campaign (seeds 1-20, shipped defaults) at commit 270174e, before
the supervisor redesign.

``--every-field`` compares every field of each report but the wall times
(e.g. the same campaign on ``--engine local`` and ``--engine ray``) and
prints both campaigns' summed episode wall times.
"""

import argparse
import json
from pathlib import Path


def load(directory: Path) -> dict[int, dict]:
    """The episode reports of a campaign directory, by seed."""
    out = {}
    for path in directory.glob("episode_*.json"):
        out[int(path.stem.split("_")[1])] = json.loads(path.read_text())
    return out


def _cell(report: dict) -> str:
    outcome = "parked" if report.get("success") else "FAILED"
    return f"{outcome} ({report['final_phase']}, {report['sim_time_s']} s)"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--every-field", action="store_true")
    args = parser.parse_args()
    before, after = load(args.before), load(args.after)
    if args.every_field:
        return compare_every_field(before, after)
    print(
        "| seed | before | after | position (mm) before / after "
        "| yaw (deg) before / after |"
    )
    print("|---|---|---|---|---|")
    same = 0
    for seed in sorted(set(before) & set(after)):
        a, b = before[seed], after[seed]
        keys = ("final_position_error_m", "final_yaw_error_deg", "sim_time_s")
        same += all(a[k] == b[k] for k in keys)
        print(
            f"| {seed} | {_cell(a)} | {_cell(b)} "
            f"| {a[keys[0]] * 1e3:.4f} / {b[keys[0]] * 1e3:.4f} "
            f"| {a[keys[1]]:.4f} / {b[keys[1]]:.4f} |"
        )
    both = len(set(before) & set(after))
    print(f"\nidentical to the last digit: {same} of {both}")
    missing = sorted(set(before) ^ set(after))
    if missing:
        print(f"in one directory only: seeds {missing}")
    return 0 if same == both else 1


VOLATILE = {"wall_time_s", "realtime_factor", "episode_wall_time_s"}


def compare_every_field(before: dict, after: dict) -> int:
    """Exit status 0 iff every seed's reports agree in every field but
    the wall times."""
    seeds = sorted(set(before) & set(after))
    differ = [
        s
        for s in seeds
        if {k: v for k, v in before[s].items() if k not in VOLATILE}
        != {k: v for k, v in after[s].items() if k not in VOLATILE}
    ]
    for name, runs in (("first", before), ("second", after)):
        wall = sum(runs[s].get("episode_wall_time_s", 0.0) for s in seeds)
        print(f"{name}: {len(seeds)} episodes, {wall:.1f} s of episode wall")
    print(
        f"identical in every field but the wall times: "
        f"{len(seeds) - len(differ)} of {len(seeds)}"
        + (f" (differ: {differ})" if differ else "")
    )
    return 0 if not differ else 1


if __name__ == "__main__":
    raise SystemExit(main())
