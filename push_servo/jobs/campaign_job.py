"""``push-servo campaign``: N seeded parking episodes, on a local process
pool or a Ray cluster, resumable (``push_servo.campaign``)."""

import os

from push_servo.campaign.runner import run_campaign

HELP = (
    "run a seeded parking campaign on a local process pool or a Ray "
    "cluster: one JSON report per episode, summary.json, episodes.csv, "
    "campaign.png"
)


def add_arguments(parser) -> None:
    parser.add_argument(
        "--episodes", type=int, required=True, help="number of episodes"
    )
    parser.add_argument(
        "--first-seed", type=int, default=1, help="seed of the first episode"
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="episodes at a time (default: the number of cores)",
    )
    parser.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help="a local process pool (default) or Ray tasks",
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="the Ray cluster to join (default: start a local Ray)",
    )
    parser.add_argument(
        "--out", metavar="DIR", required=True, help="output folder"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="run again the seeds already in DIR",
    )


def run(args) -> int:
    from push_servo.config_io import ConfigError

    if args.episodes < 1:
        raise ConfigError(f"--episodes: must be >= 1 (got {args.episodes})")
    if args.first_seed < 0:
        raise ConfigError(f"--first-seed: must be >= 0 (got {args.first_seed})")
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    summary = run_campaign(
        out=args.out,
        seeds=seeds,
        scenario_file=args.scenario,
        overrides=args.overrides,
        engine=args.engine,
        jobs=args.jobs,
        ray_address=args.ray_address,
        force=args.force,
    )
    print(
        f"{summary['successes']} of {summary['episodes']} parked "
        f"({summary['ceiling']} beyond what ideal pushers can park), "
        f"{summary['errors']} raised; wrote {args.out}/summary.json, "
        "episodes.csv, campaign.png"
    )
    return 0
