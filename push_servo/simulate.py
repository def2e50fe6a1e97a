"""Runs a diagram headless, with a progress line and an optional recording."""

import sys
import time
from pathlib import Path

from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    Simulator,
    SimulatorConfig,
)
from pydrake.systems.framework import Context, Diagram

# Meshcat's web server listens here unless the user asks otherwise: a
# headless recording needs no port open on other interfaces (Drake's own
# default, "*", is every interface).
DEFAULT_MESHCAT_HOST = "localhost"


def make_meshcat(*, host: str = DEFAULT_MESHCAT_HOST) -> Meshcat:
    """A ``Meshcat`` whose web server listens on ``host`` only."""
    return Meshcat(MeshcatParams(host=host))


def add_meshcat_arguments(parser) -> None:
    """``--record OUT.html`` and ``--meshcat-host HOST`` for a job."""
    parser.add_argument(
        "--record", metavar="OUT.html", help="write a Meshcat recording"
    )
    parser.add_argument(
        "--meshcat-host",
        metavar="HOST",
        default=DEFAULT_MESHCAT_HOST,
        help="interface Meshcat's web server listens on while recording "
        f"(default {DEFAULT_MESHCAT_HOST}; '*' for every interface)",
    )


def make_simulator(
    *,
    diagram: Diagram,
    config: SimulatorConfig,
    context: Context | None = None,
) -> Simulator:
    """A ``Simulator`` for ``diagram`` configured by ``config``."""
    simulator = Simulator(diagram, context) if context else Simulator(diagram)
    ApplySimulatorConfig(config, simulator)
    return simulator


def advance_with_progress(
    *,
    simulator: Simulator,
    duration: float,
    label: str = "simulating",
    step: float = 0.25,
    stream=sys.stderr,
    stop=None,
) -> float:
    """Advances ``simulator`` by ``duration`` seconds and returns the wall
    time it took. Prints a progress line every ``step`` simulated seconds
    (to ``stream``, or nothing if None). ``stop`` is an optional callable
    that ends the run early when it returns True.
    """
    context = simulator.get_context()
    t0 = context.get_time()
    t_end = t0 + duration
    start = time.perf_counter()
    simulator.Initialize()
    t = t0
    while t < t_end - 1e-12:
        t = min(t + step, t_end)
        simulator.AdvanceTo(t)
        wall = time.perf_counter() - start
        if stream is not None:
            rate = (t - t0) / wall if wall > 0 else float("inf")
            stream.write(
                f"\r{label}: t = {t - t0:6.2f} / {duration:.2f} s"
                f"  ({rate:4.2f}x realtime)"
            )
            stream.flush()
        if stop is not None and stop():
            break
    if stream is not None:
        stream.write("\n")
    return time.perf_counter() - start


def set_default_view(*, meshcat: Meshcat) -> None:
    """Points the Meshcat camera at the work area from the front left."""
    meshcat.SetCameraPose(
        camera_in_world=[1.9, 1.3, 1.4], target_in_world=[0.45, 0.0, 0.15]
    )


def write_recording(
    *, meshcat: Meshcat, visualizer: MeshcatVisualizer, path: str | Path
) -> Path:
    """Publishes the visualizer's recording and writes it as one
    self-contained HTML file (``Meshcat.StaticHtml``)."""
    visualizer.StopRecording()
    visualizer.PublishRecording()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(meshcat.StaticHtml())
    return path
