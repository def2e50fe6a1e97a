"""Scoring of a tracking run (P2 sec. III-F, Fig. 3): the scorer's side.

Everything here reads ground truth (the simulated marker pose, the true head
pose) and is used only for the report and the plots, after the run; none of
it is fed to the controller.

Definitions used by the report:

- task-space error ``e(t) = |p_WT(t) - p_Wd(t)|`` [m]: the true marker
  position (simulated plant, logged arm state) against the desired circle;
- visual-space error ``X_s - X_sd`` [px] at each new camera frame: the
  measurement ``X_s`` of the frame taken at t_f against the target
  ``X_sd(t_f)`` of the same instant (the logged ``X_s`` is held between
  frames, and a logger samples it just before the update of its own
  instant, so a new frame appears in the log one sample late; see
  ``visual_errors``);
- windows: ``[settle, c_1)``, then after each head change ``c_i``:
  ``[c_i, c_i + settle)`` (the transient) and ``[c_i + settle, c_{i+1})``
  (settled), the last one ending at the end of the run;
- recovery time after a change ``c_i``: the time from ``c_i`` until the
  task error stays below the threshold (5 mm) until the next change (or the
  end); 0 if it never exceeds it, None if it never settles;
- rotation-estimate error: the angle [deg] of ``R_ClW_hat R_ClW_true^T``,
  with ``R_ClW_true = R_WH(t)^T R_WB`` from the head mount's schedule;
- realtime factor: simulated time / wall time.
"""

from __future__ import annotations

import dataclasses as dc
import json
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from push_servo.perception.sampling import camera_sampling
from push_servo.scene.stereo_head import camera_configs, stereo_camera_poses
from push_servo.scene.stereo_head_mount import head_pose_schedule, pose_at

RECOVERY_THRESHOLD = 0.005
"""Task-space error [m] below which the tracking counts as recovered."""

SETTLE_TIME = 2.0
"""Length [s] of the initial transient and of the windows after a change."""


@dc.dataclass
class TrackLogs:
    """The logged signals of one run, at the logging rate, as arrays.

    ``q``, ``v``, ``tau`` are (N, 7); ``p_WT`` (true marker), ``p_Wd``,
    ``X_s``, ``X_sd`` are (N, 3); ``R_ClW_hat`` and ``R_ClW_true`` are
    (N, 3, 3); ``p_WH`` (N, 3) and ``rpy_WH`` (N, 3, deg) are the true head
    pose; ``valid`` (N,).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    p_WT: np.ndarray
    p_Wd: np.ndarray
    X_s: np.ndarray
    X_sd: np.ndarray
    valid: np.ndarray
    R_ClW_hat: np.ndarray
    R_ClW_true: np.ndarray
    p_WH: np.ndarray
    rpy_WH: np.ndarray
    change_times: list[float]
    frame_period: float
    frame_offset: float


def true_tool_positions(*, plant, arm, q: np.ndarray) -> np.ndarray:
    """(N, 3) world positions of the tool marker at the joint positions
    ``q`` (N, 7), from the simulated plant (ground truth)."""
    context = plant.CreateDefaultContext()
    frame = plant.GetFrameByName("marker", arm.tool)
    out = np.empty((len(q), 3))
    for i, q_i in enumerate(q):
        plant.SetPositions(context, arm.iiwa, q_i)
        out[i] = plant.CalcPointsPositions(
            context, frame, [0.0, 0.0, 0.0], plant.world_frame()
        ).ravel()
    return out


def extract_logs(*, built, context) -> TrackLogs:
    """Reads the loggers of a ``TrackDiagram`` from the root ``context``
    and adds the ground truth (true marker, true head pose)."""

    def log(key):
        return built.logs[key].FindLog(context)

    state = log("arm_state")
    t = state.sample_times().copy()
    x = state.data().T
    n = x.shape[1] // 2
    q, v = x[:, :n], x[:, n:]

    def data(key):
        d = log(key).data().T
        return d[: len(t)]

    scenario = built.scenario
    plant = built.plant
    X_WB = RigidTransform(
        plant.GetFrameByName("iiwa_link_0", built.arm.iiwa)
        .GetFixedPoseInBodyFrame()
        .GetAsMatrix4()
    )
    X_WL0, _ = stereo_camera_poses(config=scenario.stereo_head)
    left_camera, _ = camera_configs(config=scenario.stereo_head)
    period, offset = camera_sampling(camera=left_camera)
    schedule = head_pose_schedule(X_WH0=X_WL0, moves=scenario.stereo_head.moves)
    R_true = np.empty((len(t), 3, 3))
    p_WH = np.empty((len(t), 3))
    rpy_WH = np.empty((len(t), 3))
    for i, t_i in enumerate(t):
        X_WH = pose_at(schedule=schedule, t=t_i)
        R_true[i] = (X_WH.rotation().inverse() @ X_WB.rotation()).matrix()
        p_WH[i] = X_WH.translation()
        rpy_WH[i] = np.rad2deg(RollPitchYaw(X_WH.rotation()).vector())
    return TrackLogs(
        t=t,
        q=q,
        v=v,
        tau=data("tau"),
        p_WT=true_tool_positions(plant=plant, arm=built.arm, q=q),
        p_Wd=data("p_Wd"),
        X_s=data("X_s"),
        X_sd=data("X_sd"),
        valid=data("valid")[:, 0],
        R_ClW_hat=data("R_ClW").reshape(-1, 3, 3),
        R_ClW_true=R_true,
        p_WH=p_WH,
        rpy_WH=rpy_WH,
        change_times=[t_c for t_c, _ in schedule[1:] if t_c < t[-1]],
        frame_period=period,
        frame_offset=offset,
    )


def rotation_angle_deg(*, R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angle [deg] of R_a R_b^T for stacks (N, 3, 3) (or single) matrices."""
    R_a = np.asarray(R_a, float).reshape(-1, 3, 3)
    R_b = np.asarray(R_b, float).reshape(-1, 3, 3)
    trace = np.einsum("nij,nij->n", R_a, R_b)
    return np.rad2deg(np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0)))


def head_turn_rpy_deg(*, R_ClW: np.ndarray, R_ClW0: np.ndarray) -> np.ndarray:
    """(N, 3) roll-pitch-yaw [deg] of the head's turn from its initial
    pose, R_H0H = R_ClW0 R_ClW^T (about the head's own axes, as the
    scenario's moves are given), for true or estimated R_ClW (N, 3, 3)."""
    out = np.empty((len(R_ClW), 3))
    for i, R in enumerate(R_ClW):
        R_H0H = RotationMatrix.ProjectToRotationMatrix(
            np.asarray(R_ClW0) @ np.asarray(R).T
        )
        out[i] = np.rad2deg(RollPitchYaw(R_H0H).vector())
    return out


def task_errors(*, logs: TrackLogs) -> np.ndarray:
    """(N, 3) task-space error p_WT - p_Wd [m]."""
    return logs.p_WT - logs.p_Wd


def new_frame_indices(*, logs: TrackLogs) -> np.ndarray:
    """Indices of the log samples that carry a new valid X_s measurement."""
    changed = np.ones(len(logs.t), bool)
    changed[1:] = np.any(logs.X_s[1:] != logs.X_s[:-1], axis=1)
    return np.flatnonzero(changed & (logs.valid > 0.5))


def visual_errors(*, logs: TrackLogs) -> tuple[np.ndarray, np.ndarray]:
    """(t_f, X_s - X_sd(t_f)) [s, px] for each new frame, t_f being the
    time the frame was taken (the last camera sample before the log sample
    t_k that first shows it). X_sd(t_f) is extrapolated back from the log
    samples k and k + 1, which see the same head pose as the frame (the
    target is sampled with the frames, see ``SampledPose``)."""
    k = new_frame_indices(logs=logs)
    P, o = logs.frame_period, logs.frame_offset
    t_k = logs.t[k]
    t_f = o + P * np.floor((t_k - o - 1e-9) / P + 1e-6)
    t_f = np.maximum(t_f, logs.t[0])
    nxt = np.minimum(k + 1, len(logs.t) - 1)
    dt = logs.t[nxt] - t_k
    slope = np.zeros((len(k), 3))
    ok = dt > 0
    slope[ok] = (logs.X_sd[nxt[ok]] - logs.X_sd[k[ok]]) / dt[ok, None]
    X_sd = logs.X_sd[k] + (t_f - t_k)[:, None] * slope
    return t_f, logs.X_s[k] - X_sd


def report_windows(
    *, change_times: list[float], end: float, settle: float = SETTLE_TIME
) -> list[tuple[float, float, str]]:
    """The scoring windows (start, stop, label), see the module docstring.
    Changes at or after ``end`` are ignored."""
    change_times = [t_c for t_c in change_times if t_c < end]
    windows = []
    first = change_times[0] if change_times else end
    if settle < first:
        windows.append((settle, first, "settled"))
    for i, t_c in enumerate(change_times):
        t_next = change_times[i + 1] if i + 1 < len(change_times) else end
        windows.append((t_c, min(t_c + settle, t_next), "transient"))
        if t_c + settle < t_next:
            windows.append((t_c + settle, t_next, "settled"))
    return [w for w in windows if w[1] > w[0]]


def window_stats(
    *, t: np.ndarray, err: np.ndarray, start: float, stop: float
) -> dict[str, float | None]:
    """RMS and max of the norms of ``err`` (N, 3) or (N,) over [start,
    stop); None if the window holds no sample."""
    e = np.asarray(err, float)
    if e.ndim == 2:
        e = np.linalg.norm(e, axis=1)
    mask = (t >= start) & (t < stop)
    if not mask.any():
        return {"rms": None, "max": None}
    return {
        "rms": float(np.sqrt(np.mean(e[mask] ** 2))),
        "max": float(np.max(e[mask])),
    }


def recovery_time(
    *,
    t: np.ndarray,
    err: np.ndarray,
    t_change: float,
    t_end: float,
    threshold: float = RECOVERY_THRESHOLD,
) -> float | None:
    """Time after ``t_change`` until ``err`` (norms) stays below
    ``threshold`` up to ``t_end``: 0 if it never reaches the threshold,
    None if it is still above it at the last sample before ``t_end``."""
    e = np.asarray(err, float)
    if e.ndim == 2:
        e = np.linalg.norm(e, axis=1)
    mask = (t >= t_change) & (t < t_end)
    t_w, e_w = t[mask], e[mask]
    if len(t_w) == 0:
        return None
    above = np.flatnonzero(e_w >= threshold)
    if len(above) == 0:
        return 0.0
    last = above[-1]
    if last == len(t_w) - 1:
        return None
    return float(t_w[last + 1] - t_change)


def peak_joint_speeds(
    *, v: np.ndarray, t: np.ndarray, limits: np.ndarray, start: float = 0.0
) -> dict[str, list[float] | float]:
    """Peak |qdot_i| over t >= start, and its ratio to the limit."""
    mask = t >= start
    peak = np.max(np.abs(v[mask]), axis=0)
    ratio = peak / np.asarray(limits, float)
    return {
        "peak_rad_s": peak.tolist(),
        "limit_rad_s": np.asarray(limits, float).tolist(),
        "ratio": ratio.tolist(),
        "max_ratio": float(np.max(ratio)),
        "worst_joint": int(np.argmax(ratio)) + 1,
    }


def joint_velocity_limits(*, plant, arm) -> np.ndarray:
    """The iiwa's joint velocity limits of the simulated model [rad/s], in
    the order of the arm's velocities (the logged arm state)."""
    return plant.GetVelocitiesFromArray(
        arm.iiwa, plant.GetVelocityUpperLimits()
    )


def rotation_estimate_summary(
    *, logs: TrackLogs, settle: float = SETTLE_TIME
) -> dict:
    """The estimator's error over time: at the first fit, its maximum
    after the first fit, per window, and the refit delay after each head
    change (time until the estimate changes)."""
    err = rotation_angle_deg(R_a=logs.R_ClW_hat, R_b=logs.R_ClW_true)
    R = logs.R_ClW_hat.reshape(len(logs.t), 9)
    changed = np.flatnonzero(np.any(R[1:] != R[:-1], axis=1)) + 1
    out = {
        "prior_deg": float(err[0]),
        "first_fit_time": None,
        "error_at_first_fit_deg": None,
        "max_after_first_fit_deg": None,
        "final_deg": float(err[-1]),
        "refit_delay_s": [],
    }
    if len(changed):
        k = changed[0]
        out["first_fit_time"] = float(logs.t[k])
        out["error_at_first_fit_deg"] = float(err[k])
        out["max_after_first_fit_deg"] = float(np.max(err[k:]))
    end = logs.t[-1] + 1e-9
    for i, t_c in enumerate(logs.change_times):
        t_next = (
            logs.change_times[i + 1] if i + 1 < len(logs.change_times) else end
        )
        after = [k for k in changed if t_c < logs.t[k] < t_next]
        out["refit_delay_s"].append(
            float(logs.t[after[0]] - t_c) if after else None
        )
    windows = []
    for start, stop, label in report_windows(
        change_times=logs.change_times, end=end, settle=settle
    ):
        mask = (logs.t >= start) & (logs.t < stop)
        windows.append(
            {
                "start": start,
                "stop": float(min(stop, logs.t[-1])),
                "label": label,
                "mean_deg": float(np.mean(err[mask])) if mask.any() else None,
                "max_deg": float(np.max(err[mask])) if mask.any() else None,
            }
        )
    out["windows"] = windows
    return out


def make_report(
    *,
    logs: TrackLogs,
    scenario,
    wall_time: float,
    effort_limits: np.ndarray,
    velocity_limits: np.ndarray,
    settle: float = SETTLE_TIME,
    threshold: float = RECOVERY_THRESHOLD,
) -> dict:
    """The JSON-able report of a run (see the module docstring)."""
    t = logs.t
    duration = float(t[-1])
    end = duration + 1e-9
    e_task = np.linalg.norm(task_errors(logs=logs), axis=1)
    t_vis, e_vis = visual_errors(logs=logs)
    windows = []
    for start, stop, label in report_windows(
        change_times=logs.change_times, end=end, settle=settle
    ):
        task = window_stats(t=t, err=e_task, start=start, stop=stop)
        vis = window_stats(t=t_vis, err=e_vis, start=start, stop=stop)
        windows.append(
            {
                "start": start,
                "stop": float(min(stop, duration)),
                "label": label,
                "task_rms_mm": _mm(task["rms"]),
                "task_max_mm": _mm(task["max"]),
                "visual_rms_px": vis["rms"],
                "visual_max_px": vis["max"],
            }
        )
    recoveries = []
    for i, t_c in enumerate(logs.change_times):
        t_next = (
            logs.change_times[i + 1] if i + 1 < len(logs.change_times) else end
        )
        recoveries.append(
            {
                "change_time": t_c,
                "recovery_time_s": recovery_time(
                    t=t,
                    err=e_task,
                    t_change=t_c,
                    t_end=t_next,
                    threshold=threshold,
                ),
                "peak_error_mm": _mm(
                    window_stats(t=t, err=e_task, start=t_c, stop=t_next)["max"]
                ),
            }
        )
    after = window_stats(t=t, err=e_task, start=settle, stop=end)
    after_vis = window_stats(t=t_vis, err=e_vis, start=settle, stop=end)
    tau_ratio = np.max(np.abs(logs.tau), axis=0) / np.asarray(effort_limits)
    speeds = peak_joint_speeds(v=logs.v, t=t, limits=velocity_limits)
    omega = float(scenario.track.omega)
    return {
        "scenario": {
            "duration_s": duration,
            "omega_rad_s": omega,
            "radius_m": float(scenario.track.radius),
            "centre_m": list(map(float, scenario.track.centre)),
            "synthetic_features": bool(scenario.track.synthetic_features),
            "camera": {
                "width": int(scenario.stereo_head.camera.width),
                "height": int(scenario.stereo_head.camera.height),
                "fps": float(scenario.stereo_head.camera.fps),
            },
            "rig_error": float(scenario.controller.rig_error),
            "inertia_error": float(scenario.controller.inertia_error),
            "rotation_prior_error_deg": float(
                scenario.controller.rotation_prior_error_deg
            ),
            "estimate_rotation": bool(scenario.controller.estimate_rotation),
            "head_changes_s": list(logs.change_times),
        },
        "task_after_settle": {
            "from_s": settle,
            "rms_mm": _mm(after["rms"]),
            "max_mm": _mm(after["max"]),
        },
        "visual_after_settle": {
            "from_s": settle,
            "rms_px": after_vis["rms"],
            "max_px": after_vis["max"],
        },
        "windows": windows,
        "recovery": {"threshold_mm": 1e3 * threshold, "changes": recoveries},
        "rotation_estimate": rotation_estimate_summary(
            logs=logs, settle=settle
        ),
        "joint_speed": {
            **speeds,
            # Joint speeds on a circle scale with omega, so the limits allow
            # about omega / max_ratio (the transients add a little).
            "omega_allowed_rad_s": omega / speeds["max_ratio"],
        },
        "torque": {
            "max_abs_over_limit": tau_ratio.tolist(),
            "max_ratio": float(np.max(tau_ratio)),
            "within_limits": bool(np.all(tau_ratio <= 1.0 + 1e-9)),
        },
        "valid_fraction": float(np.mean(logs.valid > 0.5)),
        "wall_time_s": float(wall_time),
        "realtime_factor": duration / wall_time if wall_time > 0 else None,
    }


def write_report(*, report: dict, path: str | Path) -> Path:
    """Writes the report as indented JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    return path


def _mm(x: float | None) -> float | None:
    return None if x is None else 1e3 * x
