"""``push-servo kinematic``: P1's image-based law in a fast kinematic loop.

The object moves by P1 eq. (7) on the world plane, seen through a pinhole
camera at any pose; no contact, no arms (``push_servo.pushing.kinematic``).
"""

import json
from pathlib import Path

from push_servo.config_io import load_config
from push_servo.pushing.kinematic import (
    KinematicConfig,
    kinematic_report,
    run_kinematic,
)
from push_servo.pushing.kinematic_plots import write_kinematic_plots
from push_servo.scene.scenario import DIAGRAMS_DIR

HELP = "run P1's image-based pushing law in a kinematic closed loop"
DEFAULT = DIAGRAMS_DIR / "kinematic.yaml"


def add_arguments(parser) -> None:
    parser.add_argument("--plots", metavar="DIR", help="write PNG plots")
    parser.add_argument("--report", metavar="FILE", help="write a JSON report")


def run(args) -> int:
    config = load_config(
        schema=KinematicConfig,
        filename=args.scenario or DEFAULT,
        overrides=args.overrides,
    )
    result = run_kinematic(config=config)
    report = kinematic_report(result)
    summary = result.summary
    print(
        f"final rho {1e3 * summary['final_rho_m']:.3f} mm, "
        f"final |phi| {summary['final_phi_deg']:.4f} deg, "
        f"path {summary['path_length_m']:.3f} m"
    )
    if args.report:
        path = Path(args.report)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=2))
        print(f"wrote {path}")
    if args.plots:
        for path in write_kinematic_plots(result=result, out_dir=args.plots):
            print(f"wrote {path}")
    return 0
