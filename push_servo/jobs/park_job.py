"""``push-servo park``: two arms push the box to its goal from images."""

import json
from pathlib import Path

from push_servo.park.episode import run_park_episode
from push_servo.park.plots import write_park_plots
from push_servo.scene.scenario import load_scenario
from push_servo.simulate import (
    add_meshcat_arguments,
    make_meshcat,
    write_recording,
)

HELP = "push the box to its goal pose with both arms (the main job)"


def add_arguments(parser) -> None:
    parser.add_argument("--duration", type=float, help="simulated seconds")
    add_meshcat_arguments(parser)
    parser.add_argument("--report", metavar="FILE", help="write a JSON report")
    parser.add_argument("--plots", metavar="DIR", help="write PNG plots")


def run(args) -> int:
    scenario = load_scenario(
        filename=args.scenario,
        overrides=args.overrides,
        run_key="park.max_time",
    )
    meshcat = make_meshcat(host=args.meshcat_host) if args.record else None
    episode = run_park_episode(
        scenario=scenario, duration=args.duration, meshcat=meshcat
    )
    report, built = episode.report, episode.built
    print(json.dumps(report, indent=2))
    if args.report:
        path = Path(args.report)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=2))
        print(f"wrote {path}")
    if args.plots:
        for path in write_park_plots(
            built=built,
            context=episode.context,
            out_dir=args.plots,
            target_corners=built.target.corners,
        ):
            print(f"wrote {path}")
    if args.record:
        path = write_recording(
            meshcat=meshcat, visualizer=built.visualizer, path=args.record
        )
        print(f"wrote {path}")
    return 0
