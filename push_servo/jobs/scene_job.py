"""``push-servo scene``: simulate the backbone scene under holding control."""

import shutil
import subprocess
from pathlib import Path

from push_servo.images import rgb_array, write_png
from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import load_scenario
from push_servo.simulate import (
    add_meshcat_arguments,
    advance_with_progress,
    make_meshcat,
    make_simulator,
    set_default_view,
    write_recording,
)

HELP = "simulate the scene (arms held still) and record it"


def add_arguments(parser) -> None:
    parser.add_argument("--duration", type=float, help="simulated seconds")
    add_meshcat_arguments(parser)
    parser.add_argument(
        "--snapshot",
        metavar="DIR",
        help="write the camera images (PNG) and the diagram (DOT, SVG)",
    )


def write_graphviz(*, diagram, out_dir: Path) -> list[Path]:
    """Writes the diagram as DOT, and as SVG where Graphviz is installed."""
    dot = out_dir / "diagram.dot"
    dot.write_text(diagram.GetGraphvizString(max_depth=1))
    written = [dot]
    if shutil.which("dot"):
        svg = out_dir / "diagram.svg"
        subprocess.run(["dot", "-Tsvg", str(dot), "-o", str(svg)], check=True)
        written.append(svg)
    return written


def run(args) -> int:
    scenario = load_scenario(filename=args.scenario, overrides=args.overrides)
    duration = scenario.duration if args.duration is None else args.duration
    meshcat = make_meshcat(host=args.meshcat_host) if args.record else None
    built = BuildSceneDiagram(scenario=scenario, meshcat=meshcat)
    simulator = make_simulator(
        diagram=built.diagram, config=scenario.simulator_config
    )
    if built.visualizer is not None:
        set_default_view(meshcat=meshcat)
        built.visualizer.StartRecording(set_transforms_while_recording=False)
    wall = advance_with_progress(
        simulator=simulator, duration=duration, label="scene"
    )
    print(f"simulated {duration:.2f} s in {wall:.2f} s wall time")
    if args.record:
        path = write_recording(
            meshcat=meshcat, visualizer=built.visualizer, path=args.record
        )
        print(f"wrote {path}")
    if args.snapshot:
        out_dir = Path(args.snapshot)
        out_dir.mkdir(parents=True, exist_ok=True)
        context = simulator.get_context()
        for name in built.scene.images:
            port = built.diagram.GetOutputPort(f"{name}_image")
            rgb = rgb_array(port.Eval(context))
            print(f"wrote {write_png(rgb=rgb, path=out_dir / f'{name}.png')}")
        for path in write_graphviz(diagram=built.diagram, out_dir=out_dir):
            print(f"wrote {path}")
    return 0
