"""Plots of a parking run, like P1 Fig. 12 and 16.

- ``image_paths.png``: the last left-camera image with the paths of the box
  centre and of both tool markers drawn on it, and the goal's corners;
- ``polar_state.png``: rho (px) and phi (deg) against time;
- ``tool_velocities.png``: the image velocity (u, v components) of each
  tool marker against time.

Everything here comes from the controller's own signals (logged), except
the background image, which is what the left camera saw last.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _log(built, context, name):
    log = built.logs[name].FindLog(context)
    return log.sample_times(), log.data()


def write_park_plots(*, built, context, out_dir, target_corners=None):
    """Writes the three PNGs into ``out_dir`` and returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    t, corners = _log(built, context, "box_corners")
    valid = np.all(np.abs(corners) > 0, axis=0)
    centre = corners.reshape(4, 2, -1).mean(axis=0)

    image = built.scene.images["left"].Eval(
        built.diagram.GetSubsystemContext(
            built.diagram.GetSubsystemByName("left_image_hold"), context
        )
    )
    fig, ax = plt.subplots(figsize=(8, 6))
    ax.imshow(np.asarray(image.data)[:, :, :3])
    ax.plot(*centre[:, valid], "y-", lw=2, label="box centre")
    for name, colour in (("iiwa_left", "lime"), ("iiwa_right", "cyan")):
        _, marker = _log(built, context, f"{name}_marker")
        seen = np.any(marker != 0, axis=0)
        ax.plot(*marker[:, seen], "-", color=colour, lw=1.5, label=name)
    if target_corners is not None:
        goal = np.vstack([target_corners, target_corners[:1]])
        ax.plot(goal[:, 0], goal[:, 1], "m--", lw=1.5, label="goal")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("left camera: box centre and tool paths")
    ax.axis("off")
    paths.append(_save(fig, out / "image_paths.png"))

    t, polar = _log(built, context, "polar_state")
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    axes[0].plot(t, polar[0], "b")
    axes[0].set_ylabel("rho (px)")
    axes[1].plot(t, np.rad2deg(polar[2]), "r")
    axes[1].set_ylabel("phi (deg)")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle("image polar state (P1 eq. 6)")
    paths.append(_save(fig, out / "polar_state.png"))

    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for ax, name in zip(axes, ("iiwa_left", "iiwa_right"), strict=True):
        t, marker = _log(built, context, f"{name}_marker")
        velocity = np.gradient(marker, t, axis=1)
        ax.plot(t, velocity[0], "r", label="u")
        ax.plot(t, velocity[1], "b", label="v")
        ax.set_ylabel(f"{name} (px/s)")
        ax.set_ylim(-60, 60)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("time (s)")
    fig.suptitle("tool marker velocities in the left image (cf. P1 Fig. 16)")
    paths.append(_save(fig, out / "tool_velocities.png"))
    return paths


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
