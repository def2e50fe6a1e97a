"""The parking loop against its own floor, in one run.

    python benchmarks/bench_park.py [--duration 8] [--json OUT.json]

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
is measured apart. The figures are written as JSON too.
"""

import argparse
import dataclasses as dc
import json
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


def measure(*, duration: float) -> dict:
    scenario = load_scenario()
    camera = scenario.stereo_head.camera
    figures = {"duration_s": duration, "camera": [camera.width, camera.height]}
    wall = {}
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
        calls = timer.total_calls()
        projected_scenario = projected(scenario)
        if projected_scenario is not None:
            wall["d_park_projected"] = time_park(
                scenario=projected_scenario, duration=duration, timer=timer
            )
            figures["projected_systems_s"] = timer.by_system()
    figures["wall_s"] = wall
    figures["realtime_factor"] = {k: duration / v for k, v in wall.items()}
    figures["ratio_c_over_a"] = (
        wall["c_park_rendered"] / wall["a_floor_cameras"]
    )
    if "d_park_projected" in wall:
        figures["ratio_d_over_b"] = (
            wall["d_park_projected"] / wall["b_floor_no_cameras"]
        )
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


def report(figures: dict) -> None:
    duration = figures["duration_s"]
    print(f"{duration:.1f} s simulated, wall time and realtime factor:")
    for name, seconds in figures["wall_s"].items():
        rtf = figures["realtime_factor"][name]
        print(f"  {name:24s} {seconds:7.2f} s   {rtf:5.2f}x realtime")
    print(f"  (c)/(a) = {figures['ratio_c_over_a']:.2f}")
    if "ratio_d_over_b" in figures:
        print(f"  (d)/(b) = {figures['ratio_d_over_b']:.2f}")
    else:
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
    parser.add_argument("--json", type=Path, help="write the figures here")
    args = parser.parse_args()
    figures = measure(duration=args.duration)
    report(figures)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
