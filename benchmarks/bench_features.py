"""Time per frame of the image feature systems (BoxFeatures, ToolFeatures),
each searching the full frame and searching a window around the last
detection (the default), in one run.

Renders one left-camera image of the default scene (box at its start pose,
arms at their initial postures, markers in view) at 640 x 480 and at
1024 x 768 (the focal length scaled with the width, so both images show
the same field of view and the box covers 2.56 times more pixels in the
larger one), then times the periodic update of each system (the OpenCV
detection and the state write, the state kept from frame to frame as a
Simulator does, so the window follows the last detection) and the plain
detection functions, over ``--repeats`` frames. The full-frame and window
variants alternate frame by frame, so both see the same machine load; the
last column is the window's saving per frame, the median of the paired
differences.

    python benchmarks/bench_features.py [--repeats 50]
"""

import argparse
import time

import numpy as np
from pydrake.systems.sensors import ImageRgba8U

from push_servo.perception.box_detection import (
    BoxDetectionParams,
    box_search_window,
    detect_box_top,
)
from push_servo.perception.box_features import BoxFeatures
from push_servo.perception.roi import DEFAULT_MOTION_PX
from push_servo.perception.tool_detection import (
    detect_markers,
    marker_search_window,
)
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


def system_update(*, system, image):
    """A function running one periodic update of ``system`` on ``image``
    and keeping its result in the context (as the Simulator does)."""
    context = system.CreateDefaultContext()
    port = system.get_input_port()

    def run():
        # Re-fixing the input invalidates the cached update, as a new
        # camera frame does.
        port.FixValue(context, image)
        context.SetDiscreteState(
            system.EvalUniquePeriodicDiscreteUpdate(context)
        )

    run()  # Warm up (and the first detection, on the full frame).
    return run


def function_calls(*, rgb):
    """(name, full-frame call, window call) of the plain functions, the
    windows from the full frame's detection."""
    size = (rgb.shape[1], rgb.shape[0])
    box = detect_box_top(rgb=rgb)
    box_window = (
        box_search_window(
            bounds=box.bounds,
            motion_px=DEFAULT_MOTION_PX,
            image_size=size,
            params=BoxDetectionParams(),
        )
        if box.valid
        else None
    )
    markers = detect_markers(rgb=rgb)
    rois = {
        name: marker_search_window(
            bounds=d.bounds, motion_px=DEFAULT_MOTION_PX, image_size=size
        )
        for name, d in markers.items()
        if d.valid
    }
    return [
        (
            "detect_box_top",
            lambda: detect_box_top(rgb=rgb),
            lambda: detect_box_top(rgb=rgb, roi=box_window),
        ),
        (
            "detect_markers",
            lambda: detect_markers(rgb=rgb),
            lambda: detect_markers(rgb=rgb, rois=rois),
        ),
    ]


def time_pair(*, full, window, repeats: int):
    """Seconds per call of ``full`` and ``window``, alternated: (mean
    full, mean window, median of full - window)."""
    t_full, t_window = [], []
    for k in range(repeats):
        pair = ((full, t_full), (window, t_window))
        for run, times in pair if k % 2 == 0 else pair[::-1]:
            start = time.perf_counter()
            run()
            times.append(time.perf_counter() - start)
    t_full, t_window = np.array(t_full), np.array(t_window)
    return t_full.mean(), t_window.mean(), np.median(t_full - t_window)


def seen(*, rgb) -> str:
    box = detect_box_top(rgb=rgb)
    markers = detect_markers(rgb=rgb)
    text = "box " + ("ok" if box.valid else "NOT SEEN")
    return (
        text
        + ", markers "
        + ", ".join(
            f"{name} {'ok' if d.valid else 'NOT SEEN'}"
            for name, d in markers.items()
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()

    rows = []
    for width, height in SIZES:
        image = render(width=width, height=height)
        rgb = np.asarray(image.data)[:, :, :3].copy()
        pairs = [
            (
                name,
                system_update(system=make(max_motion_px=None), image=image),
                system_update(system=make(), image=image),
            )
            for name, make in (
                ("BoxFeatures", BoxFeatures),
                ("ToolFeatures", ToolFeatures),
            )
        ]
        pairs += function_calls(rgb=rgb)
        for name, full, window in pairs:
            times = time_pair(full=full, window=window, repeats=args.repeats)
            rows.append((f"{width} x {height}", name, times))
        rows.append((f"{width} x {height}", None, seen(rgb=rgb)))

    print(f"time per frame [ms], mean of {args.repeats} frames")
    print("(system update incl. FixValue of the image; plain function)")
    heads = ("full frame", "window", "saved (median)")
    print(
        " | ".join(
            [f"{'image':>11}", f"{'':>14}", *(f"{h:>14}" for h in heads)]
        )
    )
    print("-+-".join(["-" * 11] + ["-" * 14] * (len(heads) + 1)))
    for size, name, times in rows:
        if name is None:
            print(f"{size:>11}   ({times})")
            continue
        cells = [f"{size:>11}", f"{name:>14}"]
        cells += [f"{t * 1e3:14.2f}" for t in times]
        print(" | ".join(cells))
    print(f"camera period at 25 Hz: {1e3 / 25.0:.0f} ms")


if __name__ == "__main__":
    main()
