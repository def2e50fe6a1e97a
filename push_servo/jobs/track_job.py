"""``push-servo track``: P2 sec. III-F, one iiwa tracks a circle through the
uncalibrated stereo head while the head is moved; records, plots, scores."""

from push_servo.scene.scenario import DIAGRAMS_DIR, load_scenario
from push_servo.simulate import (
    add_meshcat_arguments,
    make_meshcat,
    set_default_view,
    write_recording,
)
from push_servo.track.plots import write_plots
from push_servo.track.report import write_report
from push_servo.track.run import simulate_track

HELP = (
    "track a circle with the adaptive visual torque controller while the "
    "stereo head moves (P2 Fig. 3): recording, plots, JSON report"
)
DEFAULT_TRACK_SCENARIO = DIAGRAMS_DIR / "track.yaml"


def add_arguments(parser) -> None:
    parser.add_argument("--duration", type=float, help="simulated seconds")
    add_meshcat_arguments(parser)
    parser.add_argument(
        "--plots", metavar="DIR", help="write the P2 Fig. 3 plots (PNG)"
    )
    parser.add_argument(
        "--report", metavar="FILE", help="write the JSON report"
    )


def print_summary(*, report: dict) -> None:
    """A few lines of the report for the terminal."""
    after = report["task_after_settle"]
    vis = report["visual_after_settle"]
    print(
        f"task error after {after['from_s']:.0f} s: RMS "
        f"{after['rms_mm']:.2f} mm, max {after['max_mm']:.2f} mm; visual "
        f"RMS {vis['rms_px']:.2f} px, max {vis['max_px']:.2f} px"
    )
    for w in report["windows"]:
        print(
            f"  [{w['start']:5.2f}, {w['stop']:5.2f}) {w['label']:9s} task "
            f"RMS {w['task_rms_mm']:5.2f} mm max {w['task_max_mm']:5.2f} mm"
            f"  visual RMS {w['visual_rms_px']:5.2f} px"
            f" max {w['visual_max_px']:5.2f} px"
        )
    for c in report["recovery"]["changes"]:
        rec = c["recovery_time_s"]
        rec = "never" if rec is None else f"{rec:.2f} s"
        print(
            f"  head moved at {c['change_time']:.2f} s: peak "
            f"{c['peak_error_mm']:.2f} mm, back under "
            f"{report['recovery']['threshold_mm']:.0f} mm after {rec}"
        )
    est = report["rotation_estimate"]
    if est["max_after_first_fit_deg"] is not None:
        print(
            f"rotation estimate: prior {est['prior_deg']:.1f} deg, max after "
            f"the first fit ({est['first_fit_time']:.2f} s) "
            f"{est['max_after_first_fit_deg']:.1f} deg, final "
            f"{est['final_deg']:.1f} deg"
        )
    speed = report["joint_speed"]
    print(
        f"peak joint speed / limit: {speed['max_ratio']:.2f} (joint "
        f"{speed['worst_joint']}); torque / limit: "
        f"{report['torque']['max_ratio']:.2f}"
    )


def run(args) -> int:
    scenario = load_scenario(
        filename=args.scenario or DEFAULT_TRACK_SCENARIO,
        overrides=args.overrides,
    )
    meshcat = make_meshcat(host=args.meshcat_host) if args.record else None
    if meshcat is not None:
        set_default_view(meshcat=meshcat)
    result = simulate_track(
        scenario=scenario, meshcat=meshcat, duration=args.duration
    )
    print(
        f"simulated {result.simulated:.2f} s in {result.wall_time:.2f} s "
        f"wall time ({result.report['realtime_factor']:.2f}x realtime)"
    )
    print_summary(report=result.report)
    if args.record:
        path = write_recording(
            meshcat=meshcat,
            visualizer=result.built.visualizer,
            path=args.record,
        )
        print(f"wrote {path}")
    if args.plots:
        for path in write_plots(
            logs=result.logs, out_dir=args.plots, report=result.report
        ):
            print(f"wrote {path}")
    if args.report:
        print(f"wrote {write_report(report=result.report, path=args.report)}")
    return 0
