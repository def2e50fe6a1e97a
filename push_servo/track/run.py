"""One tracking run: build, simulate, read the logs, score.

Shared by ``push-servo track``, the tests and the benchmarks. The scorer's
ground truth (``report.extract_logs``) is read after the run, or, for the
optional divergence stop, between simulator steps; it never enters the
diagram.
"""

from __future__ import annotations

import dataclasses as dc
import sys

import numpy as np
from pydrake.geometry import Meshcat

from push_servo.scene.scenario import Scenario
from push_servo.simulate import advance_with_progress, make_simulator
from push_servo.track.diagram import BuildTrackDiagram, TrackDiagram
from push_servo.track.report import (
    TrackLogs,
    extract_logs,
    joint_velocity_limits,
    make_report,
)


@dc.dataclass
class TrackRun:
    """A finished run: the diagram, its final context, logs and report."""

    built: TrackDiagram
    context: object
    wall_time: float
    simulated: float
    diverged: bool
    logs: TrackLogs
    report: dict


def simulate_track(
    *,
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    duration: float | None = None,
    progress: bool = True,
    diverge_error: float | None = None,
) -> TrackRun:
    """Runs the track diagram of ``scenario`` and scores it.

    Args:
        scenario: a one-arm track scenario.
        meshcat: if given, the run is recorded (``built.visualizer``).
        duration: simulated seconds (default ``scenario.duration``).
        progress: print a progress line to stderr.
        diverge_error: if given [m], stop the run early once the true task
            error exceeds it (a diverged run; the scorer's check, not fed
            to the controller).
    """
    built = BuildTrackDiagram(scenario=scenario, meshcat=meshcat)
    simulator = make_simulator(
        diagram=built.diagram, config=scenario.simulator_config
    )
    context = simulator.get_context()
    if built.visualizer is not None:
        built.visualizer.StartRecording(set_transforms_while_recording=False)
    T = scenario.duration if duration is None else duration
    diverged = [False]
    stop = None
    if diverge_error is not None:
        plant = built.plant
        plant_context = plant.GetMyContextFromRoot(context)
        reference = built.diagram.GetSubsystemByName(
            "desired_visual_trajectory"
        )
        ref_context = reference.GetMyContextFromRoot(context)
        marker = plant.GetFrameByName("marker", built.arm.tool)

        def stop():
            p_WT = plant.CalcPointsPositions(
                plant_context, marker, [0.0, 0.0, 0.0], plant.world_frame()
            ).ravel()
            p_Wd = reference.GetOutputPort("p_Wd").Eval(ref_context)
            error = np.linalg.norm(p_WT - p_Wd)
            if not np.isfinite(error) or error > diverge_error:
                diverged[0] = True
            return diverged[0]

    wall = advance_with_progress(
        simulator=simulator,
        duration=T,
        label="track",
        stream=sys.stderr if progress else None,
        stop=stop,
        step=0.25,
    )
    simulated = context.get_time()
    logs = extract_logs(built=built, context=context)
    report = make_report(
        logs=logs,
        scenario=scenario,
        wall_time=wall,
        effort_limits=built.controller.effort_limits(),
        velocity_limits=joint_velocity_limits(plant=built.plant, arm=built.arm),
    )
    report["diverged"] = diverged[0]
    return TrackRun(
        built=built,
        context=context,
        wall_time=wall,
        simulated=simulated,
        diverged=diverged[0],
        logs=logs,
        report=report,
    )
