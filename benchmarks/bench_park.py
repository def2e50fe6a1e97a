"""The parking loop against its own floor, in one run.

    python benchmarks/bench_park.py [--duration 8] [--rounds 1]
        [--json OUT.json]

Runs, in this process, on the default park scenario and for the same
simulated time (from t = 0):

(a) floor: the scene with both cameras rendering at their rate and the
    arms held by Drake's C++ ``InverseDynamicsController``;
(b) the same without cameras;
(c) the parking diagram with rendered features (cameras and OpenCV);
(d) the parking diagram with projected features (``perception.mode:
    projected``), when the scenario schema has it.

It prints the wall times, the ratios (c)/(a) and (d)/(b), the realtime
factors and the split of (c): the plant (b), the rendering (a) - (b), each
Python system by name (exclusive time in its callbacks,
``callback_timing``), and the framework rest. The render time of one frame
is measured apart. The figures are written as JSON too. With
``--rounds N`` the four runs are repeated in turn N times and each figure
is the median over the rounds (the per-round ratios are printed too): on
this machine one round's (d)/(b) moved from 2.1 to 2.7 between two runs
minutes apart.
"""

import argparse
import dataclasses as dc
import json
import statistics
import time
from pathlib import Path

from bench_scene import time_render
from callback_timing import CallbackTimer

from push_servo.park.diagram import BuildParkDiagram
from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import Scenario, load_scenario
from push_servo.simulate import advance_with_progress, make_simulator


def _simulate(*, diagram, scenario: Scenario, duration: float) -> float:
    simulator = make_simulator(
        diagram=diagram, config=scenario.simulator_config
    )
    return advance_with_progress(
        simulator=simulator, duration=duration, stream=None
    )


def time_floor(*, scenario: Scenario, duration: float) -> float:
    """Wall seconds of the scene with Drake's holding controllers."""
    built = BuildSceneDiagram(scenario=scenario)
    return _simulate(
        diagram=built.diagram, scenario=scenario, duration=duration
    )


def time_park(
    *, scenario: Scenario, duration: float, timer: CallbackTimer | None
) -> float:
    """Wall seconds of the parking diagram (callbacks timed by ``timer``
    from the first step on; building is not counted)."""
    built = BuildParkDiagram(scenario=scenario)
    if timer is not None:
        timer.reset()
    return _simulate(
        diagram=built.diagram, scenario=scenario, duration=duration
    )


def projected(scenario: Scenario) -> Scenario | None:
    """The scenario with projected features, or None if unsupported."""
    if not hasattr(scenario, "perception"):
        return None
    return dc.replace(
        scenario,
        perception=dc.replace(scenario.perception, mode="projected"),
    )


def _round(*, scenario: Scenario, duration: float) -> tuple[dict, dict]:
    """One round of (a)-(d): their wall times, and (c)'s and (d)'s splits
    by system (the latter's names prefixed ``(d) ``)."""
    wall = {}
    projected_scenario = projected(scenario)
    with CallbackTimer() as timer:
        wall["a_floor_cameras"] = time_floor(
            scenario=scenario, duration=duration
        )
        wall["b_floor_no_cameras"] = time_floor(
            scenario=dc.replace(scenario, cameras_enabled=False),
            duration=duration,
        )
        wall["c_park_rendered"] = time_park(
            scenario=scenario, duration=duration, timer=timer
        )
        systems = timer.by_system()
        systems["_calls"] = timer.total_calls()
        if projected_scenario is not None:
            wall["d_park_projected"] = time_park(
                scenario=projected_scenario, duration=duration, timer=timer
            )
            projected_systems = timer.by_system()
            systems.update(
                {f"(d) {k}": v for k, v in projected_systems.items()}
            )
    return wall, systems


def _median(values) -> float:
    return float(statistics.median(values))


def measure(*, duration: float, rounds: int = 1) -> dict:
    """The figures of ``rounds`` rounds of (a)-(d), run in turn (a, b, c,
    d, a, b, ...) so that a machine whose speed drifts weighs on all
    alike: each wall time and each ratio is the median over the rounds
    (a ratio's median of its per-round values), the per-round ratios kept
    beside them."""
    scenario = load_scenario()
    camera = scenario.stereo_head.camera
    figures = {
        "duration_s": duration,
        "camera": [camera.width, camera.height],
        "rounds": rounds,
    }
    walls, splits = [], []
    for _ in range(rounds):
        wall, systems = _round(scenario=scenario, duration=duration)
        walls.append(wall)
        splits.append(systems)
    wall = {k: _median(w[k] for w in walls) for k in walls[0]}
    systems = {k: _median(s[k] for s in splits) for k in splits[0]}
    calls = int(systems.pop("_calls"))
    if "d_park_projected" in wall:
        figures["projected_systems_s"] = {
            k[4:]: systems.pop(k) for k in list(systems) if k[:4] == "(d) "
        }
    figures["wall_s"] = wall
    figures["wall_s_per_round"] = walls
    figures["realtime_factor"] = {k: duration / v for k, v in wall.items()}
    c_over_a = [w["c_park_rendered"] / w["a_floor_cameras"] for w in walls]
    figures["ratio_c_over_a"] = _median(c_over_a)
    figures["ratio_c_over_a_per_round"] = c_over_a
    if "d_park_projected" in wall:
        d_over_b = [
            w["d_park_projected"] / w["b_floor_no_cameras"] for w in walls
        ]
        figures["ratio_d_over_b"] = _median(d_over_b)
        figures["ratio_d_over_b_per_round"] = d_over_b
    plant = wall["b_floor_no_cameras"]
    rendering = wall["a_floor_cameras"] - plant
    python = sum(systems.values())
    figures["split_c_s"] = {
        "plant (b)": plant,
        "rendering (a) - (b)": rendering,
        **{f"python: {name}": s for name, s in systems.items()},
        "framework rest": wall["c_park_rendered"] - plant - rendering - python,
    }
    figures["python_callback_calls"] = calls
    start = time.perf_counter()
    figures["render_ms_per_frame"] = 1e3 * time_render(
        width=camera.width, height=camera.height
    )
    figures["render_bench_wall_s"] = time.perf_counter() - start
    return figures


def _rounds(figures: dict, ratio: str) -> str:
    values = figures[f"ratio_{ratio}_per_round"]
    if len(values) < 2:
        return ""
    return "   (rounds: " + ", ".join(f"{v:.2f}" for v in values) + ")"


def report(figures: dict) -> None:
    duration = figures["duration_s"]
    print(f"{duration:.1f} s simulated, wall time and realtime factor:")
    for name, seconds in figures["wall_s"].items():
        rtf = figures["realtime_factor"][name]
        print(f"  {name:24s} {seconds:7.2f} s   {rtf:5.2f}x realtime")
    if figures["rounds"] > 1:
        print(f"  (medians of {figures['rounds']} rounds)")
    for ratio, label in (("c_over_a", "(c)/(a)"), ("d_over_b", "(d)/(b)")):
        if f"ratio_{ratio}" in figures:
            value = figures[f"ratio_{ratio}"]
            print(f"  {label} = {value:.2f}{_rounds(figures, ratio)}")
    if "ratio_d_over_b" not in figures:
        print("  (d) skipped: the scenario has no perception.mode")
    total = figures["wall_s"]["c_park_rendered"]
    print(f"split of (c), {total:.2f} s:")
    for name, seconds in figures["split_c_s"].items():
        print(f"  {name:44s} {seconds:7.2f} s  {100 * seconds / total:5.1f} %")
    print(
        f"  ({figures['python_callback_calls']} Python callback calls, "
        "each timed at about 1 us of overhead)"
    )
    print(f"render time per frame: {figures['render_ms_per_frame']:.1f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=8.0)
    parser.add_argument(
        "--rounds", type=int, default=1, help="rounds of (a)-(d), in turn"
    )
    parser.add_argument("--json", type=Path, help="write the figures here")
    args = parser.parse_args()
    figures = measure(duration=args.duration, rounds=args.rounds)
    report(figures)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
