"""The success rate of a wide campaign against each drawn factor, and its
failure classes with one example seed each (issue 14).

    python benchmarks/wide_report.py DIR [--out PNG] [--table MD]

DIR holds a campaign's ``episode_*.json`` (``push-servo campaign --set
campaign.kind=wide``). Writes a grid of plots (success rate per bin of
each factor, episodes per bin on top) and a Markdown table; failures that
even ideal pushers could not park (the report's ``ideal``,
``park.ceiling``) are their own classes.
"""

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from push_servo.campaign.outputs import in_ceiling

FACTORS = {
    "head elevation (deg)": lambda d: d["head_elevation_deg"],
    "head distance (m)": lambda d: d["head_distance_m"],
    "head azimuth (deg)": lambda d: abs(d["head_azimuth_deg"]),
    "baseline (m)": lambda d: d["baseline_m"],
    "box long side (m)": lambda d: max(d["box_size_m"][:2]),
    "box height (m)": lambda d: d["box_size_m"][2],
    "box mass (kg)": lambda d: d["box_mass_kg"],
    "mu table": lambda d: d["mu_table"],
    "mu fingertip": lambda d: d["mu_fingertip"],
    "start offset (m)": lambda d: d["offset_m"],
    "yaw offset (deg)": lambda d: abs(d["yaw_offset_deg"]),
    "image span": lambda d: d["span"],
}
FAULTS = {
    "head move": "head_move_deg",
    "zoom": "zoom_scale",
    "view hidden": "hidden_s",
}


def load(directory: Path) -> list[dict]:
    reports = []
    for path in sorted(directory.glob("episode_*.json")):
        report = json.loads(path.read_text())
        if report.get("drawn"):
            reports.append(report)
    return reports


def failure_table(reports: list[dict]) -> str:
    classes = Counter()
    example = {}
    for r in reports:
        if r.get("success"):
            continue
        reason = r.get("failure_reason") or r.get("error") or "unknown"
        if in_ceiling(r):  # The kinematic ceiling's.
            reason = f"beyond ideal pushers ({reason})"
        classes[reason] += 1
        example.setdefault(reason, r["seed"])
    lines = ["| failure class | episodes | example seed |", "|---|---|---|"]
    for reason, n in classes.most_common():
        lines.append(f"| {reason} | {n} | {example[reason]} |")
    return "\n".join(lines)


def plot(reports: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = list(FACTORS) + list(FAULTS)
    cols = 4
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3 * rows))
    ok = np.array([bool(r.get("success")) for r in reports])
    for ax, name in zip(axes.ravel(), panels, strict=False):
        if name in FAULTS:
            key = FAULTS[name]
            has = np.array([key in r["drawn"] for r in reports])
            labels, groups = ["without", "with"], [~has, has]
            rates = [ok[g].mean() if g.any() else np.nan for g in groups]
            counts = [int(g.sum()) for g in groups]
            ax.bar(labels, rates, color="tab:blue")
        else:
            x = np.array([FACTORS[name](r["drawn"]) for r in reports])
            edges = np.quantile(x, np.linspace(0, 1, 5))
            edges[-1] += 1e-9
            idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, 3)
            centres = 0.5 * (edges[:-1] + edges[1:])
            rates = [
                ok[idx == k].mean() if np.any(idx == k) else np.nan
                for k in range(4)
            ]
            counts = [int(np.sum(idx == k)) for k in range(4)]
            width = 0.8 * np.diff(edges)
            ax.bar(centres, rates, width=width, color="tab:blue")
            labels = centres
        for xpos, rate, n in zip(labels, rates, counts, strict=True):
            if np.isfinite(rate):
                ax.text(
                    xpos, rate, str(n), ha="center", va="bottom", fontsize=7
                )
        ax.set_ylim(0, 1.1)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("parked", fontsize=8)
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    fig.suptitle(
        f"wide campaign: {int(ok.sum())} of {len(ok)} parked "
        "(bars: share parked per quartile; numbers: episodes)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directory", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--table", type=Path, default=None)
    args = parser.parse_args()
    reports = load(args.directory)
    if not reports:
        raise SystemExit(f"no episode reports in {args.directory}")
    out = args.out or args.directory / "wide_factors.png"
    parked = sum(bool(r.get("success")) for r in reports)
    print(f"{parked} of {len(reports)} parked")
    print(f"wrote {plot(reports, out)}")
    table = failure_table(reports)
    print(table)
    if args.table:
        args.table.write_text(table + "\n")


if __name__ == "__main__":
    main()
