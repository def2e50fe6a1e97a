"""The seeded parking campaign (issue 5), now ``push-servo campaign``.

    python benchmarks/park_campaign.py --episodes 20 --jobs 2 --out DIR \
        [--set key=value ...] [--engine ray] [--force]

A thin call of ``push-servo campaign`` (``push_servo.campaign``) that keeps
this script's old default of 60 s simulated per episode
(``park.max_time=60``; a later ``--set park.max_time=...`` wins) and its
defaults of 20 episodes into ``campaign/``. See README, "The parking
campaign".
"""

import sys

from push_servo.cli import main

DEFAULTS = ["--episodes", "20", "--out", "campaign"]


def campaign_argv(argv: list[str]) -> list[str]:
    """``push-servo campaign`` arguments for this script's ``argv``."""
    argv = list(argv)
    for flag, value in zip(DEFAULTS[::2], DEFAULTS[1::2], strict=True):
        if not any(a == flag or a.startswith(flag + "=") for a in argv):
            argv += [flag, value]
    return ["campaign", "--set", "park.max_time=60", *argv]


if __name__ == "__main__":
    sys.exit(main(campaign_argv(sys.argv[1:])))
