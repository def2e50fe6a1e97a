"""The ``push-servo`` command line.

Each job is a sub-command. Every sub-command takes ``--scenario FILE`` and
any number of ``--set key=value`` overrides; a bad scenario gets a one-line
message and exit status 2.
"""

import argparse
import importlib
import sys

from push_servo.config_io import ConfigError

# Sub-command name -> module with add_arguments(parser) and run(args).
COMMANDS = {
    "scene": "push_servo.jobs.scene_job",
    "track": "push_servo.jobs.track_job",
    "kinematic": "push_servo.jobs.kinematic_job",
    "park": "push_servo.jobs.park_job",
}


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="push-servo",
        description="Two iiwa arms push a box to a goal pose, guided by an "
        "uncalibrated stereo camera (Drake).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        p.add_argument("--scenario", metavar="FILE", help="scenario YAML file")
        p.add_argument(
            "--set",
            dest="overrides",
            metavar="KEY=VALUE",
            action="append",
            default=[],
            help="override a scenario field (dotted keys), repeatable",
        )
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return args._run(args) or 0
    except ConfigError as e:
        print(f"push-servo {args.command}: error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        print(f"push-servo {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
