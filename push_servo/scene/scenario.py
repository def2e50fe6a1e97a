"""The scenario: everything that defines one episode, as typed YAML.

A ``Scenario`` is a ``dataclasses.dataclass`` read with Drake's
``yaml_load_typed`` (see :func:`push_servo.config_io.load_config`). It holds
Drake's own config types where they fit (``MultibodyPlantConfig``,
``SimulatorConfig``, ``CameraConfig``) and small dataclasses of ours for the
rest. Lengths are in metres, angles in degrees, times in seconds.
"""

import dataclasses as dc
from pathlib import Path

from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.sensors import CameraConfig

from push_servo.config_io import load_config

DIAGRAMS_DIR = Path(__file__).resolve().parents[2] / "diagrams"
DEFAULT_SCENARIO = DIAGRAMS_DIR / "default.yaml"


def _plant_config() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(
        time_step=0.001,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
    )


@dc.dataclass
class ArmConfig:
    """One iiwa arm with its pushing tool.

    ``base_xy_yaw`` places ``iiwa_link_0`` on the table top (x, y in m, yaw
    in deg). ``q0`` is the initial joint position (rad).
    """

    name: str = "iiwa_left"
    base_xy_yaw: list[float] = dc.field(default_factory=lambda: [0, 0.35, 0])
    q0: list[float] = dc.field(default_factory=lambda: [0.0] * 7)
    tool: str = "package://push_servo/tools/pusher_tool_left.sdf"


def _default_arms() -> list[ArmConfig]:
    return [
        ArmConfig(
            name="iiwa_left",
            base_xy_yaw=[0.0, 0.35, 0.0],
            q0=[0.1205, -0.036, 0.121, -1.8692, 0.0045, 1.3084, 0.0],
            tool="package://push_servo/tools/pusher_tool_left.sdf",
        ),
        ArmConfig(
            name="iiwa_right",
            base_xy_yaw=[0.0, -0.35, 0.0],
            q0=[-0.1205, -0.036, -0.121, -1.8692, -0.0045, 1.3084, 0.0],
            tool="package://push_servo/tools/pusher_tool_right.sdf",
        ),
    ]


@dc.dataclass
class BoxConfig:
    """The pushed box: its poses on the table and its physical figures.

    ``start`` and ``goal`` are (x, y, yaw_deg) of the box centre on the
    table. ``mu_table`` and ``mu_fingertip`` are the friction coefficients
    of the box-table and fingertip-box pairs (what Drake's combination rule
    must produce; the per-geometry values are derived from them).
    """

    size: list[float] = dc.field(default_factory=lambda: [0.40, 0.30, 0.15])
    mass: float = 2.0
    start: list[float] = dc.field(default_factory=lambda: [0.56, 0.06, 105.0])
    goal: list[float] = dc.field(default_factory=lambda: [0.72, -0.02, 90.0])
    mu_table: float = 0.3
    mu_fingertip: float = 0.5
    enabled: bool = True


def _default_camera() -> CameraConfig:
    return CameraConfig(
        width=640,
        height=480,
        fps=25.0,
        renderer_name="vtk",
        renderer_class="RenderEngineVtk",
        clipping_near=0.05,
        clipping_far=10.0,
    )


@dc.dataclass
class HeadMove:
    """A step change of the stereo head's true pose at ``time`` (s): a
    rotation (roll, pitch, yaw in deg about the head's own axes) and a
    translation (m, world frame). The controller is not told."""

    time: float = 4.0
    rotation_deg: list[float] = dc.field(default_factory=lambda: [0, 0, 0])
    translation: list[float] = dc.field(default_factory=lambda: [0, 0, 0])


@dc.dataclass
class StereoHeadConfig:
    """A stereo head looking at the table.

    The left camera sits at ``position`` and looks at ``look_at``; the right
    camera is ``baseline`` metres along the left camera's +x (image right).
    ``roll_deg`` turns the head about its optical axis. ``focal_px`` sets
    the focal length of both cameras in pixels (it overrides
    ``camera.focal``). ``camera`` carries the rest of the intrinsics and
    the rate (Drake's ``CameraConfig``; its pose fields are ignored).
    ``moves`` changes the head's pose during the run (P2 sec. III-F).
    """

    position: list[float] = dc.field(default_factory=lambda: [1.30, 0, 1.35])
    look_at: list[float] = dc.field(default_factory=lambda: [0.50, 0, 0])
    roll_deg: float = 0.0
    baseline: float = 0.15
    focal_px: float = 560.0
    camera: CameraConfig = dc.field(default_factory=_default_camera)
    moves: list[HeadMove] = dc.field(default_factory=list)


@dc.dataclass
class RecordingConfig:
    """The Meshcat recording of a run."""

    enabled: bool = True
    publish_period: float = 0.04
    show_proximity: bool = False


@dc.dataclass
class ControllerConfig:
    """What the controller is given instead of calibration, and its rates.

    ``rig_error``: relative error of the nominal stereo-rig model (focal
    lengths and baseline; principal points get a fifth of it).
    ``inertia_error``: relative error of the nominal inertial parameters
    the adaptive controllers start from. ``rotation_prior_error_deg``: how
    far the rough initial guess of the camera-to-robot rotation is from
    the truth (a person pointing the head at the table); the online
    estimate (P2 eq. 15) replaces it once the arm has moved, unless
    ``estimate_rotation`` is false. ``rotation_window``: pairs in the
    estimator's sliding window (at the camera rate).
    """

    rig_error: float = 0.05
    inertia_error: float = 0.2
    rotation_prior_error_deg: float = 10.0
    estimate_rotation: bool = True
    rotation_window: int = 40
    torque_period: float = 0.002


@dc.dataclass
class TrackConfig:
    """P2 sec. III-F: the tool marker tracks a horizontal circle,
    centre + radius (sin wt, cos wt, 0), given in the 3-D visual space."""

    centre: list[float] = dc.field(default_factory=lambda: [0.5, 0.0, 0.4])
    radius: float = 0.2
    omega: float = 1.0
    synthetic_features: bool = False


@dc.dataclass
class Scenario:
    """One episode: the scene, the sensors and how long to simulate."""

    plant_config: MultibodyPlantConfig = dc.field(default_factory=_plant_config)
    simulator_config: SimulatorConfig = dc.field(
        default_factory=SimulatorConfig
    )
    arms: list[ArmConfig] = dc.field(default_factory=_default_arms)
    box: BoxConfig = dc.field(default_factory=BoxConfig)
    stereo_head: StereoHeadConfig = dc.field(default_factory=StereoHeadConfig)
    cameras_enabled: bool = True
    recording: RecordingConfig = dc.field(default_factory=RecordingConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    track: TrackConfig = dc.field(default_factory=TrackConfig)
    duration: float = 5.0
    seed: int = 0


def load_scenario(
    *, filename: str | Path | None = None, overrides: list[str] | None = None
) -> Scenario:
    """Loads a scenario file (the default one if None) with overrides."""
    return load_config(
        schema=Scenario,
        filename=DEFAULT_SCENARIO if filename is None else filename,
        overrides=overrides,
    )
