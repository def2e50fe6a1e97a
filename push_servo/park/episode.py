"""One parking episode: build, simulate until done, score (ground truth).

``run_park_episode`` is what ``push-servo park`` and ``push-servo
campaign`` (``push_servo.campaign``) run. The report reads ground truth (the
box's pose, the plant's contacts) for scoring only; nothing of it reaches
the controller.
"""

import dataclasses as dc
import math
import sys
import time

import numpy as np
from pydrake.geometry import Meshcat

from push_servo.park.campaign import failure_reason, parked
from push_servo.park.contact_monitor import contact_summary
from push_servo.park.diagram import (
    LOG_PERIOD,
    BuildParkDiagram,
    ParkDiagram,
    box_pose,
    box_pose_errors,
)
from push_servo.park.phases import OUTCOME_TEXT, Outcome, Phase
from push_servo.pushing.plan import PushPlan, plan_status
from push_servo.scene.scenario import Scenario
from push_servo.simulate import (
    advance_with_progress,
    make_simulator,
    set_default_view,
)


@dc.dataclass
class ParkEpisode:
    report: dict
    built: ParkDiagram
    context: object


def run_park_episode(
    *,
    scenario: Scenario,
    duration: float | None = None,
    meshcat: Meshcat | None = None,
    stream=sys.stderr,
    label: str = "park",
) -> ParkEpisode:
    """Runs one episode until the supervisor is done (or has failed) or
    ``duration`` (default ``scenario.park.max_time``) has passed."""
    duration = scenario.park.max_time if duration is None else duration
    built = BuildParkDiagram(scenario=scenario, meshcat=meshcat)
    simulator = make_simulator(
        diagram=built.diagram, config=scenario.simulator_config
    )
    context = simulator.get_context()
    controller_context = built.controller.GetMyContextFromRoot(context)
    phase_port = built.controller.GetOutputPort("phase")
    plant = built.scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    phase_times: dict[str, float] = {}
    phase_log: list[tuple[float, str]] = [(0.0, Phase.WAIT.name)]
    max_tilt = [0.0]
    last = [Phase.WAIT, 0.0]

    def finished() -> bool:
        """Records the phases' durations and the box tilt (sampled at each
        progress step, 0.25 s) and ends the run when the task is over."""
        t = context.get_time()
        phase = Phase(int(phase_port.Eval(controller_context)[0]))
        phase_times[last[0].name] = phase_times.get(last[0].name, 0.0) + (
            t - last[1]
        )
        if phase != last[0]:
            phase_log.append((t, phase.name))
        last[:] = [phase, t]
        tilt = box_pose_errors(
            plant=plant, plant_context=plant_context, scenario=scenario
        )[2]
        max_tilt[0] = max(max_tilt[0], tilt)
        return phase in (Phase.DONE, Phase.FAILED)

    if built.visualizer is not None:
        set_default_view(meshcat=meshcat)
        built.visualizer.StartRecording(set_transforms_while_recording=False)
    start = time.perf_counter()
    advance_with_progress(
        simulator=simulator,
        duration=duration,
        label=label,
        stop=finished,
        stream=stream,
    )
    wall = time.perf_counter() - start
    report = park_report(
        built=built,
        context=context,
        phase_times=phase_times,
        phase_log=phase_log,
        max_tilt=max_tilt[0],
        wall=wall,
    )
    return ParkEpisode(report=report, built=built, context=context)


def _lost_time(built: ParkDiagram, context) -> float:
    """Seconds after the plan during which the box was not seen."""
    log = built.logs["polar_state"].FindLog(context).data()
    plan = built.logs["plan"].FindLog(context).data()
    planned = np.array([plan_status(p) != "not seen" for p in plan.T], bool)
    lost = planned & ~np.isfinite(log[0])
    return float(np.count_nonzero(lost) * LOG_PERIOD)


def _phase_at(phase_log, t) -> str:
    """The phase the log shows at time ``t`` (to its 0.25 s sampling)."""
    names = [name for t0, name in phase_log if t0 <= t]
    return names[-1] if names else phase_log[0][1]


def park_report(
    *, built: ParkDiagram, context, phase_times, phase_log, max_tilt, wall
):
    """The JSON report of an episode (see README and issue 5)."""
    scenario = built.scenario
    plant = built.scene.plant
    controller = built.controller
    controller_context = controller.GetMyContextFromRoot(context)

    def out(name):
        return controller.GetOutputPort(name).Eval(controller_context)

    position, yaw, tilt = box_pose_errors(
        plant=plant,
        plant_context=plant.GetMyContextFromRoot(context),
        scenario=scenario,
    )
    phase = Phase(int(out("phase")[0]))
    polar, prediction = out("polar_state"), out("prediction")
    plan = PushPlan.from_vector(out("plan"))
    nan2 = [math.nan, math.nan]
    sim_time = context.get_time()
    monitor = built.contact_monitor
    contacts = contact_summary(
        monitor.get_output_port().Eval(monitor.GetMyContextFromRoot(context)),
        plant=plant,
    )
    for contact in contacts.values():
        first = contact["first_time_s"]
        contact["first_phase"] = (
            None if first is None else _phase_at(phase_log, first)
        )
    report = {
        "success": parked(
            position=position,
            yaw=yaw,
            max_tilt=max_tilt,
            contacts=contacts,
        ),
        "final_position_error_m": position,
        "final_yaw_error_deg": yaw,
        "final_box_tilt_deg": tilt,
        # Where the box ended, (x, y, yaw deg) on the table.
        "final_box_pose": box_pose(
            plant=plant, plant_context=plant.GetMyContextFromRoot(context)
        ),
        "max_box_tilt_deg": max_tilt,
        "time_to_converge_s": sim_time if phase == Phase.DONE else None,
        "phase_times_s": phase_times,
        # [t (s), phase entered], sampled at the progress steps (0.25 s).
        "phase_log": [[t, name] for t, name in phase_log],
        "planned": plan is not None,
        # "planned", "refused" (no feasible push) or "not seen" (the box or
        # a marker never in both images).
        "plan_status": plan_status(out("plan")),
        "push_direction_obj": nan2 if plan is None else plan.y_obj.tolist(),
        "pushing_points_obj_m": (
            2 * nan2 if plan is None else plan.p_obj.ravel().tolist()
        ),
        "plan_prediction": {
            "converges": bool(prediction[0] > 0.5),
            "position_error_m": float(prediction[1]),
            "yaw_error_deg": float(prediction[2]),
            "time_s": float(prediction[3]),
        },
        "features_lost_s": _lost_time(built, context),
        "contacts": contacts,
        "final_phase": phase.name,
        "outcome": OUTCOME_TEXT[Outcome(int(out("outcome")[0]))],
        "final_rho_px": float(polar[0]),
        "final_phi_deg": math.degrees(float(polar[2])),
        "sim_time_s": sim_time,
        "wall_time_s": wall,
        "realtime_factor": sim_time / wall,
    }
    report["failure_reason"] = failure_reason(report)
    return report
