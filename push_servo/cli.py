"""The ``push-servo`` command line.

Each job is a sub-command. Every sub-command takes ``--scenario FILE`` and
any number of ``--set key=value`` overrides; a bad scenario gets a one-line
message and exit status 2. Any other error from deeper down (Drake,
OpenCV, ...) is printed as one line too, with exit status 1; ``--debug``
shows its full traceback.
"""

import argparse
import importlib
import math
import sys
import traceback

from push_servo.config_io import ConfigError

# Sub-command name -> module with add_arguments(parser) and run(args).
COMMANDS = {
    "scene": "push_servo.jobs.scene_job",
    "track": "push_servo.jobs.track_job",
    "kinematic": "push_servo.jobs.kinematic_job",
    "park": "push_servo.jobs.park_job",
    "campaign": "push_servo.jobs.campaign_job",
}


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="push-servo",
        description="Two iiwa arms push a box to a goal pose, guided by an "
        "uncalibrated stereo camera (Drake).",
    )
    parser.add_argument(
        "--debug",
        dest="debug_all",
        action="store_true",
        help="show the full traceback of an error",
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
        p.add_argument(
            "--debug",
            action="store_true",
            help="show the full traceback of an error",
        )
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def one_line(error: BaseException) -> str:
    """The error's message on one line (Drake's may span several)."""
    text = " ".join(str(error).split())
    return text or type(error).__name__


def _check_arguments(args) -> None:
    duration = getattr(args, "duration", None)
    if duration is not None and not (math.isfinite(duration) and duration >= 0):
        raise ConfigError(f"--duration: must be >= 0 s (got {duration})")


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    debug = args.debug or args.debug_all
    prefix = f"push-servo {args.command}: error:"
    try:
        _check_arguments(args)
        return args._run(args) or 0
    except (ConfigError, FileNotFoundError) as e:
        if debug:
            traceback.print_exc()
        print(f"{prefix} {one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"push-servo {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # Anything from deeper down: one line.
        if debug:
            traceback.print_exc()
            hint = ""
        else:
            hint = " (--debug shows the traceback)"
        print(
            f"{prefix} {type(e).__name__}: {one_line(e)}{hint}",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
