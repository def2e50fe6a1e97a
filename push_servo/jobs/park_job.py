"""``push-servo park``: two arms push the box to its goal from images."""

import json
import time
from pathlib import Path

from pydrake.geometry import Meshcat

from push_servo.park.controller import target_corners
from push_servo.park.diagram import BuildParkDiagram, box_pose_errors
from push_servo.park.plots import write_park_plots
from push_servo.park.supervisor import Phase
from push_servo.scene.scenario import load_scenario
from push_servo.simulate import (
    advance_with_progress,
    make_simulator,
    set_default_view,
    write_recording,
)

HELP = "push the box to its goal pose with both arms (the main job)"
SUCCESS_POSITION_M = 0.01
SUCCESS_YAW_DEG = 2.0


def add_arguments(parser) -> None:
    parser.add_argument("--duration", type=float, help="simulated seconds")
    parser.add_argument(
        "--record", metavar="OUT.html", help="write a Meshcat recording"
    )
    parser.add_argument("--report", metavar="FILE", help="write a JSON report")
    parser.add_argument("--plots", metavar="DIR", help="write PNG plots")


def run(args) -> int:
    scenario = load_scenario(filename=args.scenario, overrides=args.overrides)
    duration = (
        scenario.park.max_time if args.duration is None else args.duration
    )
    meshcat = Meshcat() if args.record else None
    built = BuildParkDiagram(scenario=scenario, meshcat=meshcat)
    simulator = make_simulator(
        diagram=built.diagram, config=scenario.simulator_config
    )
    context = simulator.get_context()
    controller_context = built.controller.GetMyContextFromRoot(context)
    phase_port = built.controller.GetOutputPort("phase")

    plant = built.scene.plant
    phase_times: dict[str, float] = {}
    max_tilt = [0.0]
    last = [Phase.WAIT, 0.0]

    def finished() -> bool:
        """Records the phases' durations and the box tilt (ground truth,
        for the report only; sampled at each progress step, 0.25 s), and
        ends the run when the task is over."""
        t = context.get_time()
        phase = Phase(int(phase_port.Eval(controller_context)[0]))
        phase_times[last[0].name] = phase_times.get(last[0].name, 0.0) + (
            t - last[1]
        )
        last[:] = [phase, t]
        _, _, tilt = box_pose_errors(
            plant=plant,
            plant_context=plant.GetMyContextFromRoot(context),
            scenario=scenario,
        )
        max_tilt[0] = max(max_tilt[0], tilt)
        return phase in (Phase.DONE, Phase.FAILED)

    if built.visualizer is not None:
        set_default_view(meshcat=meshcat)
        built.visualizer.StartRecording(set_transforms_while_recording=False)
    start = time.perf_counter()
    advance_with_progress(
        simulator=simulator, duration=duration, label="park", stop=finished
    )
    wall = time.perf_counter() - start
    position, yaw, tilt = box_pose_errors(
        plant=plant,
        plant_context=plant.GetMyContextFromRoot(context),
        scenario=scenario,
    )
    polar = built.controller.GetOutputPort("polar_state").Eval(
        controller_context
    )
    sim_time = context.get_time()
    plan = built.controller.GetOutputPort("plan").Eval(controller_context)
    converged = Phase(int(phase_port.Eval(controller_context)[0])) == Phase.DONE
    report = {
        "success": bool(
            position < SUCCESS_POSITION_M and abs(yaw) < SUCCESS_YAW_DEG
        ),
        "final_position_error_m": position,
        "final_yaw_error_deg": yaw,
        "final_box_tilt_deg": tilt,
        "max_box_tilt_deg": max_tilt[0],
        "time_to_converge_s": sim_time if converged else None,
        "phase_times_s": phase_times,
        "push_direction_obj": [float(plan[1]), float(plan[2])],
        "pushing_points_obj_m": [float(v) for v in plan[3:7]],
        "final_phase": Phase(int(phase_port.Eval(controller_context)[0])).name,
        "final_rho_px": float(polar[0]),
        "final_phi_deg": float(polar[2]) * 57.29577951308232,
        "sim_time_s": sim_time,
        "wall_time_s": wall,
        "realtime_factor": sim_time / wall,
    }
    print(json.dumps(report, indent=2))
    if args.report:
        path = Path(args.report)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=2))
        print(f"wrote {path}")
    if args.plots:
        for path in write_park_plots(
            built=built,
            context=context,
            out_dir=args.plots,
            target_corners=target_corners(target_image=built.target_image),
        ):
            print(f"wrote {path}")
    if args.record:
        path = write_recording(
            meshcat=meshcat, visualizer=built.visualizer, path=args.record
        )
        print(f"wrote {path}")
    return 0
