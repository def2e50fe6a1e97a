"""Render time per colour frame, and what it is made of, in one process.

Builds the default scene with the project's own builders (its renderer,
its cameras), then renders ``--frames`` frames of the left and the right
camera with each variant, the variants interleaved in blocks of
``--block`` frames so that all see the same machine load. Between two
frames an arm joint moves by 1e-4 rad, so every frame is rendered anew.
Prints the median and least ms per frame and writes them as JSON with
``--out``.

Variants (``RenderEngineVtkParams`` variants are extra renderers added to
the same SceneGraph context, so they render the same geometry):

* ``sensor``: the scene's ``RgbdSensor`` colour port (what a simulation
  pays per frame), ``zoom``: the same through ``ZoomCamera``;
* ``query``: ``QueryObject.RenderColorImage`` with the scene's renderer;
* ``copy``: a second renderer with the scene's parameters (the same cost
  as ``query`` unless the engine's state matters);
* ``exposure``, ``shadows``, ``ssao``, ``pbr``: one option on;
* ``depth``, ``label``: the other image types of the same camera;
* ``bare``: an empty SceneGraph, same camera and renderer parameters
  (the renderer's fixed cost per frame: clear, passes, read-back);
* ``sky``: the scene's renderer looking up, away from all geometry;
* ``half``: the scene's renderer at 320 x 240 (the cost per pixel);
* ``to_numpy``: the feature systems' image conversion of one frame.

``--env LP_NUM_THREADS=0,1,2`` re-runs the script once per value of an
environment variable read when the GL context is made (llvmpipe's
rasterizer threads; ``LP_NATIVE_VECTOR_WIDTH``, ``GALLIUM_DRIVER``), one
process after the other, ``--rounds`` times in turn, and prints the
``sensor`` medians per value.

    python benchmarks/bench_render.py [--frames 40] [--out OUT.json]
    python benchmarks/bench_render.py --env LP_NUM_THREADS=0,1,2 [--rounds 2]
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    ColorRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
    SceneGraph,
    SsaoParameter,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo

from push_servo.images import as_rgb
from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import Scenario, ZoomStep
from push_servo.scene.stereo_head import (
    camera_configs,
    render_engine_params,
)

SIDES = ("left", "right")


def _camera(core: RenderCameraCore, renderer: str, scale: float = 1.0):
    info = core.intrinsics()
    scaled = CameraInfo(
        width=round(info.width() * scale),
        height=round(info.height() * scale),
        focal_x=info.focal_x() * scale,
        focal_y=info.focal_y() * scale,
        center_x=info.center_x() * scale,
        center_y=info.center_y() * scale,
    )
    return ColorRenderCamera(
        RenderCameraCore(
            renderer,
            scaled,
            core.clipping(),
            core.sensor_pose_in_camera_body(),
        ),
        False,
    )


def _params(**options) -> RenderEngineVtkParams:
    params = render_engine_params(camera=Scenario().stereo_head.camera)
    for name, value in options.items():
        setattr(params, name, value)
    return params


PARAM_VARIANTS = {
    "copy": {},
    "exposure": {"exposure": 1.0},
    "shadows": {"cast_shadows": True},
    "ssao": {"ssao": SsaoParameter()},
    "pbr": {"force_to_pbr": True},
}


class Bench:
    """The scene, its extra renderers and one render function per variant."""

    def __init__(self, *, with_zoom: bool):
        scenario = Scenario()
        if with_zoom:
            scenario.stereo_head.zooms = [ZoomStep(time=100.0)]
        self.built = BuildSceneDiagram(scenario=scenario)
        diagram = self.built.diagram
        self.context = diagram.CreateDefaultContext()
        self.plant = self.built.scene.plant
        self.plant_context = self.plant.GetMyMutableContextFromRoot(
            self.context
        )
        self.q = self.plant.GetPositions(self.plant_context)
        self.sg = self.built.scene.scene_graph
        self.sg_context = self.sg.GetMyMutableContextFromRoot(self.context)
        for name, options in PARAM_VARIANTS.items():
            self.sg.AddRenderer(
                self.sg_context, name, MakeRenderEngineVtk(_params(**options))
            )
        configs = camera_configs(config=scenario.stereo_head)
        self.X_WC = {
            c.name: RigidTransform(c.X_PB.GetDeterministicValue())
            for c in configs
        }
        color, depth = configs[0].MakeCameras()
        self.core = color.core()
        self.depth = depth
        self.sensors = {
            s: diagram.GetSubsystemByName(f"{s}_camera") for s in SIDES
        }
        self.world = self.sg.model_inspector().world_frame_id()
        self.bare = _bare_scene()
        self.zoom = with_zoom

    def step(self, i: int) -> None:
        self.q[0] += 1e-4 * (-1) ** i
        self.plant.SetPositions(self.plant_context, self.q)

    def query(self):
        return self.sg.get_query_output_port().Eval(self.sg_context)

    def variants(self) -> dict:
        """name -> f(side) that renders one frame of that camera."""
        core, world = self.core, self.world
        cams = {n: _camera(core, n) for n in ["vtk", *PARAM_VARIANTS]}
        half = _camera(core, "vtk", 0.5)
        label = _camera(core, "vtk")
        X_up = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0, 0, 5])

        def port(side):
            sensor = self.sensors[side]
            p = sensor.GetOutputPort("color_image")
            return p.Eval(sensor.GetMyContextFromRoot(self.context))

        out = {"zoom" if self.zoom else "sensor": port}
        if self.zoom:
            return out
        out["query"] = lambda s: self.query().RenderColorImage(
            cams["vtk"], world, self.X_WC[s]
        )
        for name in PARAM_VARIANTS:
            out[name] = lambda s, c=cams[name]: self.query().RenderColorImage(
                c, world, self.X_WC[s]
            )
        out["depth"] = lambda s: self.query().RenderDepthImage(
            self.depth, world, self.X_WC[s]
        )
        out["label"] = lambda s: self.query().RenderLabelImage(
            label, world, self.X_WC[s]
        )
        out["bare"] = lambda s: self.bare(cams["vtk"], self.X_WC[s])
        out["sky"] = lambda s: self.query().RenderColorImage(
            cams["vtk"], world, X_up
        )
        out["half"] = lambda s: self.query().RenderColorImage(
            half, world, self.X_WC[s]
        )
        frame = port("left")
        out["to_numpy"] = lambda s: as_rgb(np.asarray(frame.data))
        return out


def _bare_scene():
    """render(camera, X_WC) on an empty SceneGraph with the scene's
    renderer parameters."""
    builder = DiagramBuilder()
    sg = builder.AddSystem(SceneGraph())
    sg.AddRenderer("vtk", MakeRenderEngineVtk(_params()))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    sg_context = sg.GetMyContextFromRoot(context)
    world = sg.model_inspector().world_frame_id()

    def render(camera, X_WC):
        query = sg.get_query_output_port().Eval(sg_context)
        return query.RenderColorImage(camera, world, X_WC)

    render.keep = (diagram, context)
    return render


def measure(*, frames: int, block: int) -> dict:
    benches = [Bench(with_zoom=False), Bench(with_zoom=True)]
    runs = [(b, name, f) for b in benches for name, f in b.variants().items()]
    times = {name: {s: [] for s in SIDES} for _, name, _ in runs}
    for bench, _, f in runs:  # Warm up every renderer and shader.
        for side in SIDES:
            bench.step(0)
            f(side)
    i = 0
    while min(len(times[n]["left"]) for n in times) < frames:
        for bench, name, f in runs:
            for _ in range(block):
                for side in SIDES:
                    i += 1
                    bench.step(i)
                    start = time.perf_counter()
                    f(side)
                    times[name][side].append(time.perf_counter() - start)
    return {
        name: {
            side: {
                "median_ms": 1e3 * float(np.median(t)),
                "min_ms": 1e3 * float(np.min(t)),
                "frames": len(t),
            }
            for side, t in sides.items()
        }
        for name, sides in times.items()
    }


def report(figures: dict) -> None:
    print(f"{'variant':10s} {'left ms':>16s} {'right ms':>16s}")
    print(f"{'':10s} {'median':>8s}{'least':>8s} {'median':>8s}{'least':>8s}")
    for name, sides in figures.items():
        cells = "".join(
            f" {sides[s]['median_ms']:8.1f}{sides[s]['min_ms']:8.1f}"
            for s in SIDES
        )
        print(f"{name:10s}{cells}")


def env_runs(*, setting: str, rounds: int, frames: int) -> dict:
    """The sensor medians per value of ``NAME=v1,v2``, one process at a
    time."""
    variable, values = setting.split("=", 1)
    values = values.split(",")
    out = {v: [] for v in values}
    for _ in range(rounds):
        for value in values:
            env = dict(os.environ, **{variable: value})
            cmd = [sys.argv[0], "--frames", str(frames), "--only-sensor"]
            result = subprocess.run(
                [sys.executable, *cmd],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            figures = json.loads(result.stdout.splitlines()[-1])
            out[value].append(figures["sensor"]["left"]["median_ms"])
    for value, medians in out.items():
        cells = " ".join(f"{m:6.1f}" for m in medians)
        print(f"{variable}={value}: sensor left median ms {cells}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--block", type=int, default=2)
    parser.add_argument("--env", help="NAME=v1,v2, e.g. LP_NUM_THREADS=0,2")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--only-sensor", action="store_true")
    parser.add_argument("--out", type=Path, help="write the figures here")
    args = parser.parse_args()
    if args.env:
        figures = env_runs(
            setting=args.env,
            rounds=args.rounds,
            frames=args.frames,
        )
    elif args.only_sensor:
        bench = Bench(with_zoom=False)
        port = bench.variants()["sensor"]
        times = []
        for i in range(args.frames + 3):
            bench.step(i)
            start = time.perf_counter()
            port("left")
            times.append(time.perf_counter() - start)
        median = 1e3 * float(np.median(times[3:]))
        figures = {"sensor": {"left": {"median_ms": median}}}
        print(json.dumps(figures))
        return
    else:
        figures = measure(frames=args.frames, block=args.block)
        report(figures)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(figures, indent=2) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
