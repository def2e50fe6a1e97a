"""Where the time of a parking run goes: a profile split by component.

    python benchmarks/bench_park.py [--duration 8]

Simulates the default park scenario under cProfile and groups the time by
the Python code of each component; what is left is Drake's C++ (the plant
step and the VTK rendering of both cameras). cProfile slows the Python
parts, so read the shares, not the absolute figures, and compare with the
realtime factor of an unprofiled run printed first.

The C++ rest is then split with two direct measurements from the same run:
the plant alone (the scene without cameras, arms held, same duration) and
the rendering (two cameras x 25 Hz x duration x the measured time of one
640x480 frame, ``bench_scene.time_render``).
"""

import argparse
import cProfile
import pstats
import time

from bench_scene import time_render, time_scene
from pydrake.systems.analysis import Simulator

from push_servo.park.diagram import BuildParkDiagram
from push_servo.scene.scenario import Scenario, load_scenario

# Group -> substrings of a profile entry's file name or function name. The
# regressor's Drake dynamics calls and OpenCV's calls are builtins, matched
# by their names.
GROUPS = {
    "adaptive torque controllers": (
        "control/",
        "CalcInverseDynamics",
        "CalcBiasTerm",
        "CalcGravityGeneralizedForces",
        "CalcJacobian",
    ),
    "features (OpenCV)": ("perception/",),
    "stereo visual space": ("stereo/", "triangulatePoints"),
    "supervisor, polar law, allocation": ("park/", "pushing/"),
}


def _is_opencv(filename: str, function: str) -> bool:
    """OpenCV's functions profile as ``<name>`` builtins, unlike numpy's
    and pydrake's ``<built-in method ...>``."""
    return (
        filename == "~"
        and function.startswith("<")
        and not function.startswith(("<built-in", "<method"))
    )


def run(*, duration: float, profile: cProfile.Profile | None) -> float:
    built = BuildParkDiagram(scenario=load_scenario())
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(0.1)
    start = time.perf_counter()
    if profile:
        profile.enable()
    simulator.AdvanceTo(0.1 + duration)
    if profile:
        profile.disable()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=8.0)
    args = parser.parse_args()
    wall = run(duration=args.duration, profile=None)
    print(
        f"unprofiled: {args.duration:.1f} s in {wall:.1f} s wall, "
        f"realtime factor {args.duration / wall:.2f}"
    )
    profile = cProfile.Profile()
    total = run(duration=args.duration, profile=profile)
    stats = pstats.Stats(profile).stats
    share = dict.fromkeys(GROUPS, 0.0)
    for (filename, _, function), (_, _, tottime, _, _) in stats.items():
        where = f"{filename} {function}"
        if _is_opencv(filename, function):
            where = "perception/"
        for group, patterns in GROUPS.items():
            if any(p in where for p in patterns):
                share[group] += tottime
                break
    python = sum(share.values())
    print(f"profiled: {total:.1f} s wall")
    for group, seconds in share.items():
        print(f"  {group:36s} {seconds:6.1f} s  {100 * seconds / total:4.0f} %")
    rest = total - python
    print(
        f"  {'Drake C++ (plant, rendering), rest':36s} {rest:6.1f} s  "
        f"{100 * rest / total:4.0f} %"
    )
    plant = time_scene(
        scenario=Scenario(cameras_enabled=False), duration=args.duration
    )
    scenario = load_scenario()
    frames = 2 * scenario.stereo_head.camera.fps * args.duration
    render = frames * time_render(width=640, height=480)
    print(f"split of the unprofiled {wall:.1f} s (direct measurements):")
    for name, seconds in (
        ("plant (scene without cameras)", plant),
        (f"rendering ({frames:.0f} frames)", render),
        ("controllers, features, framework", wall - plant - render),
    ):
        print(f"  {name:36s} {seconds:6.1f} s  {100 * seconds / wall:4.0f} %")


if __name__ == "__main__":
    main()
