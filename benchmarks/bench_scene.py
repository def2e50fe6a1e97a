"""Backbone speed: the scene with and without the stereo head, and the
render time per frame at two resolutions. Ratios are from one run.

    python benchmarks/bench_scene.py [--duration 5]
"""

import argparse
import time

from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import Scenario
from push_servo.simulate import advance_with_progress, make_simulator


def time_scene(*, scenario: Scenario, duration: float) -> float:
    built = BuildSceneDiagram(scenario=scenario)
    simulator = make_simulator(
        diagram=built.diagram, config=scenario.simulator_config
    )
    return advance_with_progress(
        simulator=simulator, duration=duration, stream=None
    )


def time_render(*, width: int, height: int, repeats: int = 30) -> float:
    scenario = Scenario()
    scenario.stereo_head.camera.width = width
    scenario.stereo_head.camera.height = height
    built = BuildSceneDiagram(scenario=scenario)
    context = built.diagram.CreateDefaultContext()
    camera = built.diagram.GetSubsystemByName("left_camera")
    camera_context = camera.GetMyContextFromRoot(context)
    port = camera.color_image_output_port()
    port.Eval(camera_context)  # Warm up the renderer.
    plant = built.scene.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q = plant.GetPositions(plant_context)
    start = time.perf_counter()
    for i in range(repeats):
        # Move the scene a little so that every Eval renders anew.
        q[0] += 1e-4 * (-1) ** i
        plant.SetPositions(plant_context, q)
        port.Eval(camera_context)
    return (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=5.0)
    args = parser.parse_args()
    with_cameras = time_scene(scenario=Scenario(), duration=args.duration)
    without = time_scene(
        scenario=Scenario(cameras_enabled=False), duration=args.duration
    )
    print(f"scene, {args.duration:.1f} s simulated (wall time):")
    print(f"  with the two 640x480 cameras at 25 Hz: {with_cameras:6.2f} s")
    print(f"  without cameras:                       {without:6.2f} s")
    ratio = with_cameras / without
    print(f"  ratio with / without:                  {ratio:6.2f}")
    print("render time per colour frame (one camera):")
    for width, height in [(640, 480), (1024, 768)]:
        ms = 1e3 * time_render(width=width, height=height)
        print(f"  {width}x{height}: {ms:6.2f} ms")


if __name__ == "__main__":
    main()
