"""The projected-features parking diagram (bench_park's (d)) of several
git revisions, timed alternately in one run.

    python benchmarks/ab_park.py REV [REV ...] [--rounds 3] [--duration 8]
        [--floor] [--systems] [--json OUT.json]

Each revision (``WT`` for the working tree) is extracted with ``git
archive`` (``revisions.py``'s way) and run in a child process of its own,
one at a time, the revisions taking turns round after round, so that a
busy machine weighs on all alike. A child builds (d) on the default
scenario, times ``Simulator.AdvanceTo(duration)`` (building not counted)
and reports the wall time, the process's CPU time (less sensitive to the
other processes of a busy machine), the simulator's step count and the
final plant state. ``--floor`` adds bench_park's (b), the working tree's
scene without cameras, to every round, and with it (d)/(b) per
revision. ``--systems`` times every Python system's callbacks in the
children too (the working tree's ``callback_timing``, about a
microsecond per call, alike for all) and reports each system's median
seconds per revision. The report gives the medians and their change
against the first revision, and how far each revision's final box pose
lies from the first's (position in mm, yaw in degrees; "bitwise equal"
when the whole plant state is).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from revisions import extract_package

_ROOT = Path(__file__).resolve().parent.parent

_CHILD = r"""
import dataclasses as dc, json, sys, time
import push_servo
from push_servo.park.diagram import BuildParkDiagram
from push_servo.scene.scenario import load_scenario
from push_servo.simulate import make_simulator

timer = None
if len(sys.argv) > 3:
    sys.path.insert(0, sys.argv[3])
    from callback_timing import CallbackTimer
    timer = CallbackTimer().__enter__()
scenario = load_scenario()
if sys.argv[2] == "floor":
    from push_servo.scene.builder import BuildSceneDiagram
    built = BuildSceneDiagram(
        scenario=dc.replace(scenario, cameras_enabled=False)
    )
else:
    scenario = dc.replace(
        scenario, perception=dc.replace(scenario.perception, mode="projected")
    )
    built = BuildParkDiagram(scenario=scenario)
simulator = make_simulator(
    diagram=built.diagram, config=scenario.simulator_config
)
simulator.Initialize()
if timer is not None:
    timer.reset()
start, start_cpu = time.perf_counter(), time.process_time()
simulator.AdvanceTo(float(sys.argv[1]))
wall = time.perf_counter() - start
cpu = time.process_time() - start_cpu
systems = {} if timer is None else timer.by_system()
plant = built.scene.plant
context = plant.GetMyContextFromRoot(simulator.get_context())
X_WB = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("box"))
print(json.dumps({
    "wall_s": wall,
    "cpu_s": cpu,
    "package": push_servo.__file__,
    "steps": simulator.get_num_steps_taken(),
    "systems_s": systems,
    "box_p": X_WB.translation().tolist(),
    "box_R": X_WB.rotation().matrix().tolist(),
    "state": plant.GetPositionsAndVelocities(context).tolist(),
}))
"""


def extract(revision: str, into: Path) -> Path:
    """The package of ``revision`` (``WT``: the working tree) in ``into``."""
    if revision == "WT":
        return _ROOT
    target = into / revision.replace("/", "_").replace("~", "-")
    target.mkdir()
    extract_package(revision, target)
    return target


def run(
    source: Path, duration: float, what: str = "park", systems: bool = False
) -> dict:
    timing = [str(_ROOT / "benchmarks")] if systems else []
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(duration), what, *timing],
        cwd=source,
        env={**os.environ, "PYTHONPATH": str(source)},
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def pose_difference(a: dict, b: dict) -> tuple[float, float]:
    """(mm, deg) between the final box poses of two runs."""
    dp = math.dist(a["box_p"], b["box_p"]) * 1e3
    Ra, Rb = a["box_R"], b["box_R"]
    trace = sum(Ra[i][k] * Rb[i][k] for i in range(3) for k in range(3))
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (trace - 1) / 2))))
    return dp, angle


def _print_systems(revisions, results, summary) -> None:
    """Each Python system's median seconds per revision (``--systems``),
    largest first in the first revision; into ``summary`` too."""
    medians = {}
    for r in revisions:
        rounds = [x["systems_s"] for x in results[(r, "park")]]
        names = {n for x in rounds for n in x}
        medians[r] = {
            n: statistics.median(x.get(n, 0.0) for x in rounds) for n in names
        }
        summary[f"{r} park"]["systems_s"] = medians[r]
    names = sorted(
        {n for m in medians.values() for n in m},
        key=lambda n: -medians[revisions[0]].get(n, 0.0),
    )
    print("Python systems, median seconds:")
    print("  " + "".join(f"{r[:10]:>11s}" for r in revisions))
    for n in names:
        cells = "".join(f"{medians[r].get(n, 0.0):11.2f}" for r in revisions)
        print(f"  {cells}  {n}")
    totals = "".join(f"{sum(medians[r].values()):11.2f}" for r in revisions)
    print(f"  {totals}  (all)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("revisions", nargs="+")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=8.0)
    parser.add_argument(
        "--floor",
        action="store_true",
        help="time bench_park's (b) (the working tree's scene without "
        "cameras, Drake's holding controllers) in each round too",
    )
    parser.add_argument(
        "--systems",
        action="store_true",
        help="time each Python system's callbacks (callback_timing)",
    )
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    runs = [(r, "park") for r in args.revisions]
    if args.floor:
        runs.append(("WT", "floor"))
    results = {run_: [] for run_ in runs}
    with tempfile.TemporaryDirectory(prefix="ab_park_") as tmp:
        sources = {r: extract(r, Path(tmp)) for r in set(args.revisions)}
        sources.setdefault("WT", _ROOT)
        for k in range(args.rounds):
            for r, what in runs:
                result = run(sources[r], args.duration, what, args.systems)
                assert result["package"].startswith(str(sources[r]))
                results[(r, what)].append(result)
                print(
                    f"round {k + 1}: {r:12s} {what:5s} "
                    f"{result['wall_s']:6.2f} s wall {result['cpu_s']:6.2f} "
                    "s CPU",
                    flush=True,
                )
    reference = results[runs[0]][0]
    summary = {}
    print(
        f"{args.duration:.1f} s simulated, median of {args.rounds} rounds, "
        "wall and CPU seconds (change against the first):"
    )
    base = None
    for r, what in runs:
        walls = [x["wall_s"] for x in results[(r, what)]]
        cpus = [x["cpu_s"] for x in results[(r, what)]]
        wall, cpu = statistics.median(walls), statistics.median(cpus)
        if base is None:
            base = (wall, cpu)
        entry = {"median_wall_s": wall, "median_cpu_s": cpu, "walls_s": walls}
        entry["cpus_s"] = cpus
        line = (
            f"  {r:12s} {what:5s} {wall:6.2f} ({wall - base[0]:+6.2f}) "
            f"{cpu:6.2f} ({cpu - base[1]:+6.2f})"
        )
        if what == "park":
            final = results[(r, what)][0]
            dp, dyaw = pose_difference(reference, final)
            same = final["state"] == reference["state"]
            entry.update(box_mm=dp, box_deg=dyaw, state_bitwise_equal=same)
            line += (
                f"  box {dp:.1e} mm {dyaw:.1e} deg"
                f"  {'bitwise equal' if same else 'differs'}"
            )
        summary[f"{r} {what}"] = entry
        print(line)
    floor = summary.get("WT floor")
    if floor is not None:
        for r in args.revisions:
            entry = summary[f"{r} park"]
            ratio = entry["median_wall_s"] / floor["median_wall_s"]
            entry["ratio_d_over_b"] = ratio
            print(f"  (d)/(b) {r:12s} {ratio:.2f}")
    if args.systems:
        _print_systems(args.revisions, results, summary)
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")


if __name__ == "__main__":
    main()
