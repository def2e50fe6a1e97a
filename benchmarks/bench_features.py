"""Time per frame of the image feature systems (BoxFeatures, ToolFeatures).

Renders one left-camera image of the default scene (box at its start pose,
arms at their initial postures, markers in view) at 640 x 480 and at
1024 x 768 (the focal length scaled with the width, so both images show
the same field of view and the box covers 2.56 times more pixels in the
larger one), then times the periodic update of each system (the OpenCV
detection and the state write) over ``--repeats`` frames.

    python benchmarks/bench_features.py [--repeats 50]
"""

import argparse
import time

import numpy as np
from pydrake.systems.sensors import ImageRgba8U

from push_servo.perception.box_detection import detect_box_top
from push_servo.perception.box_features import BoxFeatures
from push_servo.perception.tool_detection import detect_markers
from push_servo.perception.tool_features import ToolFeatures
from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import Scenario

SIZES = ((640, 480), (1024, 768))


def render(*, width: int, height: int):
    """The left camera's image of the default scene at a size."""
    scenario = Scenario()
    head = scenario.stereo_head
    head.focal_px *= width / head.camera.width
    head.camera.width, head.camera.height = width, height
    head.camera.output_delay = 0.0  # A synchronous camera renders on Eval.
    scenario.recording.enabled = False
    built = BuildSceneDiagram(scenario=scenario)
    context = built.diagram.CreateDefaultContext()
    camera = built.diagram.GetSubsystemByName("left_camera")
    image = camera.color_image_output_port().Eval(
        camera.GetMyContextFromRoot(context)
    )
    copy = ImageRgba8U(width, height)  # A copy that outlives the diagram.
    copy.mutable_data[:] = image.data
    return copy


def time_update(*, system, image, repeats: int) -> float:
    """Mean seconds per periodic update of ``system`` on ``image``."""
    context = system.CreateDefaultContext()
    port = system.get_input_port()
    port.FixValue(context, image)
    system.EvalUniquePeriodicDiscreteUpdate(context)  # Warm up.
    start = time.perf_counter()
    for _ in range(repeats):
        # Re-fixing the input invalidates the cached update, as a new
        # camera frame does.
        port.FixValue(context, image)
        system.EvalUniquePeriodicDiscreteUpdate(context)
    return (time.perf_counter() - start) / repeats


def time_function(*, function, rgb, repeats: int) -> float:
    """Mean seconds per call of a plain detection function on ``rgb``."""
    function(rgb=rgb)  # Warm up.
    start = time.perf_counter()
    for _ in range(repeats):
        function(rgb=rgb)
    return (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()

    rows = []
    for width, height in SIZES:
        image = render(width=width, height=height)
        rgb = np.asarray(image.data)[:, :, :3].copy()
        box = detect_box_top(rgb=rgb)
        markers = detect_markers(rgb=rgb)
        seen = "box " + ("ok" if box.valid else "NOT SEEN")
        seen += ", markers " + ", ".join(
            f"{name} {'ok' if d.valid else 'NOT SEEN'}"
            for name, d in markers.items()
        )
        n = args.repeats
        times = (
            time_update(system=BoxFeatures(), image=image, repeats=n),
            time_function(function=detect_box_top, rgb=rgb, repeats=n),
            time_update(system=ToolFeatures(), image=image, repeats=n),
            time_function(function=detect_markers, rgb=rgb, repeats=n),
        )
        rows.append((f"{width} x {height}", times, seen))

    heads = ("BoxFeatures", "detect_box_top", "ToolFeatures", "detect_markers")
    print(f"time per frame [ms], mean of {args.repeats} frames")
    print("(system update incl. FixValue of the image; plain function)")
    print(" | ".join([f"{'image':>11}", *(f"{h:>14}" for h in heads)]))
    print("-+-".join(["-" * 11] + ["-" * 14] * len(heads)))
    for size, times, seen in rows:
        cells = [f"{size:>11}", *(f"{t * 1e3:14.2f}" for t in times)]
        print(" | ".join(cells) + f"   ({seen})")
    print(f"camera period at 25 Hz: {1e3 / 25.0:.0f} ms")


if __name__ == "__main__":
    main()
