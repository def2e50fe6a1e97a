"""Plots of a kinematic run, in the style of P1 Fig. 7, 12 and 16.

``write_kinematic_plots`` writes four PNGs:

- ``world_trajectory.png``: the box outline every few seconds and the path
  of its centre on the table (P1 Fig. 7), start, goal and push direction;
- ``image_trajectory.png``: the same in the image, with the target
  outline, the centre's path and both tools' paths (P1 Fig. 12, 2nd row);
- ``state.png``: ``rho`` and ``phi`` versus time, measured (image) and true
  (world) (P1 Fig. 12, 4th row), and ``alpha``;
- ``pusher_speeds.png``: the tools' image velocity components (P1 Fig.
  16), ``v`` and ``omega`` with the eq. (43) bound.
"""

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from push_servo.pushing.kinematic import (  # noqa: E402
    KinematicResult,
    box_corners_world,
)


def _closed(p):
    return np.vstack([p, p[:1]])


def _snapshots(n, count=8):
    return np.unique(np.linspace(0, n - 1, count).round().astype(int))


def _world(result: KinematicResult, ax):
    size = result.config.box_size_m
    goal = np.array(result.config.goal_pose, dtype=float)
    goal[2] = math.radians(goal[2])
    for k in _snapshots(len(result.t)):
        c = _closed(box_corners_world(pose=result.pose_W[k], size=size))
        ax.plot(c[:, 0], c[:, 1], color="0.6", lw=0.8)
    c = _closed(box_corners_world(pose=goal, size=size))
    ax.plot(c[:, 0], c[:, 1], "g--", lw=1.2, label="goal")
    ax.plot(result.pose_W[:, 0], result.pose_W[:, 1], "b-", label="centre")
    p0 = result.pose_W[0]
    to_true = np.asarray(size) / np.asarray(result.config.nominal_box_size_m)
    y = result.direction.y_obj * to_true
    y = y / np.linalg.norm(y)
    c0, s0 = math.cos(p0[2]), math.sin(p0[2])
    yw = np.array([c0 * y[0] - s0 * y[1], s0 * y[0] + c0 * y[1]])
    ax.annotate(
        "",
        xy=p0[:2] + 0.15 * yw,
        xytext=p0[:2],
        arrowprops=dict(arrowstyle="->", color="r", lw=1.5),
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("world plane (arrow: push direction)")
    ax.legend(loc="best", fontsize=8)


def _image(result: KinematicResult, ax):
    for k in _snapshots(len(result.t)):
        c = _closed(result.corners_image[k])
        ax.plot(c[:, 0], c[:, 1], color="0.6", lw=0.8)
    c = _closed(result.target_corners)
    ax.plot(c[:, 0], c[:, 1], "g--", lw=1.2, label="target")
    ax.plot(result.G_image[:, 0], result.G_image[:, 1], "b-", label="G")
    if np.isfinite(result.tools_image).all():
        ax.plot(*result.tools_image[:, 0].T, "c-", lw=1, label="left tool")
        ax.plot(*result.tools_image[:, 1].T, "m-", lw=1, label="right tool")
    cam = result.camera
    ax.plot(
        [0, cam.width, cam.width, 0, 0],
        [0, 0, cam.height, cam.height, 0],
        "k:",
        lw=0.8,
    )
    ax.set_xlim(*_limits(result, 0, cam.width))
    ax.set_ylim(*_limits(result, 1, cam.height)[::-1])
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.set_title("image")
    ax.legend(loc="best", fontsize=8)


def _limits(result, axis, extent):
    values = np.concatenate(
        [
            result.corners_image[..., axis].ravel(),
            result.target_corners[:, axis],
            [0.0, extent],
        ]
    )
    lo, hi = values.min(), values.max()
    pad = 0.05 * (hi - lo)
    return lo - pad, hi + pad


def _state(result: KinematicResult, axes):
    t = result.t
    axes[0].plot(t, result.x_image[:, 0], label="rho_bar (px)")
    ax2 = axes[0].twinx()
    ax2.plot(t, 1000 * result.x_world[:, 0], "k--", lw=0.8)
    ax2.set_ylabel("rho (mm), dashed")
    axes[0].set_ylabel("rho_bar (px)")
    for j, name in ((2, "phi"), (1, "alpha")):
        ax = axes[1] if j == 2 else axes[2]
        ax.plot(t, np.degrees(result.x_image[:, j]), label=f"{name}_bar")
        ax.plot(
            t,
            np.degrees(result.x_world[:, j]),
            "k--",
            lw=0.8,
            label=f"{name} (world)",
        )
        ax.set_ylabel(f"{name} (deg)")
        ax.legend(loc="best", fontsize=8)
    axes[2].set_xlabel("t (s)")


def _speeds(result: KinematicResult, axes):
    t = result.t
    names = ("left", "right")
    for i, ax in enumerate(axes[:2]):
        ax.plot(t, result.v_tools[:, i, 0], "r-", label="u component")
        ax.plot(t, result.v_tools[:, i, 1], "b-", label="v component")
        ax.set_ylabel(f"{names[i]} tool (px/s)")
        ax.legend(loc="best", fontsize=8)
    ax = axes[2]
    ax.plot(t, result.v, label="v (px/s)")
    ax.set_ylabel("v (px/s)")
    ax3 = ax.twinx()
    ax3.plot(t, result.omega, "g-", lw=1, label="omega")
    ax3.plot(t, result.omega_raw, "g:", lw=1, label="omega (24-25 raw)")
    ax3.set_ylabel("omega (rad/s)")
    ax3.legend(loc="best", fontsize=8)
    ax.set_xlabel("t (s)")


def write_kinematic_plots(*, result: KinematicResult, out_dir) -> list[Path]:
    """Writes the PNGs described in the module note; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    if not result.feasible or result.t.size == 0:
        return paths

    fig, ax = plt.subplots(figsize=(6, 5))
    _world(result, ax)
    paths.append(_save(fig, out / "world_trajectory.png"))

    fig, ax = plt.subplots(figsize=(6, 5))
    _image(result, ax)
    paths.append(_save(fig, out / "image_trajectory.png"))

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    _state(result, axes)
    paths.append(_save(fig, out / "state.png"))

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    _speeds(result, axes)
    paths.append(_save(fig, out / "pusher_speeds.png"))
    return paths


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
