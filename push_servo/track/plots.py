"""Plots of a tracking run in the layout of P2 Fig. 3.

(a) task-space position errors [m] vs time, (b) visual-space errors [px]
vs time, (c) the stereo head's pose parameters vs time (true, from the head
mount's schedule; the orientation implied by the online estimate; the
rotation-estimate error), (d) the tracked trajectory in task space against
the desired circle. Ground truth is read here for plotting only.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.gridspec import GridSpecFromSubplotSpec  # noqa: E402

from push_servo.track.report import (  # noqa: E402
    RECOVERY_THRESHOLD,
    TrackLogs,
    head_turn_rpy_deg,
    rotation_angle_deg,
    task_errors,
    visual_errors,
)

AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")


def _mark_changes(*, ax, logs: TrackLogs, label: bool = False) -> None:
    for i, t_c in enumerate(logs.change_times):
        ax.axvline(
            t_c,
            color="0.4",
            linestyle=":",
            linewidth=1.0,
            label="head moved" if label and i == 0 else None,
        )


def plot_task_error(*, ax, logs: TrackLogs) -> None:
    """(a) Task-space error components and norm [m]."""
    e = task_errors(logs=logs)
    for k, name in enumerate("xyz"):
        ax.plot(
            logs.t, e[:, k], color=AXIS_COLOURS[k], lw=0.9, label=f"e_{name}"
        )
    ax.plot(logs.t, np.linalg.norm(e, axis=1), color="k", lw=1.2, label="|e|")
    ax.axhline(RECOVERY_THRESHOLD, color="k", lw=0.7, ls="--")
    ax.axhline(-RECOVERY_THRESHOLD, color="k", lw=0.7, ls="--")
    _mark_changes(ax=ax, logs=logs, label=True)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("task-space error [m]")
    ax.set_title("(a) task-space position error (dashed: 5 mm)")
    ax.legend(loc="upper right", fontsize=7, ncol=5)
    ax.grid(alpha=0.3)


def plot_visual_error(*, ax, logs: TrackLogs) -> None:
    """(b) Visual-space error X_s - X_sd [px] at the camera frames."""
    t, e = visual_errors(logs=logs)
    for k, name in enumerate(("x_s", "y_s", "z_s")):
        ax.plot(t, e[:, k], color=AXIS_COLOURS[k], lw=0.9, label=name)
    _mark_changes(ax=ax, logs=logs)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("visual error [px]")
    ax.set_title("(b) 3-D visual-space error X_s - X_sd")
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    ax.grid(alpha=0.3)


def plot_head_pose(*, axes, logs: TrackLogs) -> None:
    """(c) Head position, orientation (true and estimated) and the
    rotation-estimate error, on three stacked axes."""
    ax_p, ax_r, ax_e = axes
    dp = 1e3 * (logs.p_WH - logs.p_WH[0])
    for k, name in enumerate("xyz"):
        ax_p.plot(logs.t, dp[:, k], color=AXIS_COLOURS[k], label=name)
    ax_p.set_ylabel("shift [mm]")
    ax_p.set_title(
        "(c) stereo head pose vs its initial pose (solid: true; dashed: "
        "implied by the R_ClW estimate)",
        fontsize=10,
    )
    ax_p.legend(loc="upper left", fontsize=7, ncol=3)
    # The turn R_H0H of the head from its initial pose, as roll-pitch-yaw
    # about the head's own axes (the convention of the scenario's moves).
    rpy = head_turn_rpy_deg(R_ClW=logs.R_ClW_true, R_ClW0=logs.R_ClW_true[0])
    rpy_hat = head_turn_rpy_deg(R_ClW=logs.R_ClW_hat, R_ClW0=logs.R_ClW_true[0])
    for k, name in enumerate(("roll", "pitch", "yaw")):
        ax_r.plot(logs.t, rpy[:, k], color=AXIS_COLOURS[k], label=name)
        ax_r.plot(logs.t, rpy_hat[:, k], color=AXIS_COLOURS[k], ls="--", lw=0.9)
    ax_r.set_ylabel("turn [deg]")
    ax_r.legend(loc="upper left", fontsize=7, ncol=3)
    err = rotation_angle_deg(R_a=logs.R_ClW_hat, R_b=logs.R_ClW_true)
    ax_e.plot(logs.t, err, color="k")
    ax_e.set_ylabel("est. error [deg]")
    ax_e.set_xlabel("time [s]")
    ax_e.set_ylim(bottom=0.0)
    for ax in axes:
        _mark_changes(ax=ax, logs=logs)
        ax.grid(alpha=0.3)
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)


def plot_trajectory(*, ax, logs: TrackLogs) -> None:
    """(d) The tracked path and the desired circle in task space (3-D)."""
    ax.plot(*logs.p_Wd.T, color="0.5", lw=2.0, label="desired")
    ax.plot(*logs.p_WT.T, color="tab:blue", lw=0.9, label="tracked")
    ax.scatter(*logs.p_WT[0], color="tab:green", s=15, label="start")
    for t_c in logs.change_times:
        k = int(np.searchsorted(logs.t, t_c))
        if k < len(logs.t):
            ax.scatter(*logs.p_WT[k], color="tab:red", s=15)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    z = logs.p_Wd[:, 2].mean()
    ax.set_zlim(z - 0.05, z + 0.05)
    ax.set_title("(d) task-space trajectory (red: head moved)")
    ax.legend(loc="upper left", fontsize=7)


def plot_figure3(*, logs: TrackLogs, report: dict | None = None):
    """The four panels on one figure (returns the matplotlib Figure)."""
    fig = plt.figure(figsize=(13, 9.5))
    grid = fig.add_gridspec(2, 2, hspace=0.3, wspace=0.22)
    plot_task_error(ax=fig.add_subplot(grid[0, 0]), logs=logs)
    plot_visual_error(ax=fig.add_subplot(grid[0, 1]), logs=logs)
    sub = GridSpecFromSubplotSpec(3, 1, subplot_spec=grid[1, 0], hspace=0.1)
    first = fig.add_subplot(sub[0])
    axes = [first] + [fig.add_subplot(sub[i], sharex=first) for i in (1, 2)]
    plot_head_pose(axes=axes, logs=logs)
    plot_trajectory(ax=fig.add_subplot(grid[1, 1], projection="3d"), logs=logs)
    fig.suptitle(_title(report=report))
    return fig


def _title(*, report: dict | None) -> str:
    if report is None:
        return "P2 Fig. 3 reproduction"
    s = report["scenario"]
    after = report["task_after_settle"]
    features = "synthetic features" if s["synthetic_features"] else "cameras"
    return (
        f"circle r = {s['radius_m']} m, w = {s['omega_rad_s']} rad/s, "
        f"{features}; task RMS after {after['from_s']:.0f} s "
        f"{after['rms_mm']:.1f} mm (max {after['max_mm']:.1f} mm)"
    )


def write_plots(
    *, logs: TrackLogs, out_dir: str | Path, report: dict | None = None
) -> list[Path]:
    """Writes fig3.png (all panels) and one PNG per panel to ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    def save(fig, name):
        path = out_dir / name
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        written.append(path)

    save(plot_figure3(logs=logs, report=report), "fig3.png")
    for name, draw in [
        ("fig3a_task_error.png", plot_task_error),
        ("fig3b_visual_error.png", plot_visual_error),
    ]:
        fig, ax = plt.subplots(figsize=(7, 4))
        draw(ax=ax, logs=logs)
        save(fig, name)
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    plot_head_pose(axes=list(axes), logs=logs)
    save(fig, "fig3c_head_pose.png")
    fig = plt.figure(figsize=(7, 6))
    plot_trajectory(ax=fig.add_subplot(projection="3d"), logs=logs)
    save(fig, "fig3d_trajectory.png")
    return written
