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

from push_servo import resources
from push_servo.config_io import ConfigError, load_config
from push_servo.scene.checks import check_fields

# The scenario files (package data, see push_servo.resources).
DIAGRAMS_DIR = resources.diagrams_dir()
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
    # Home: tool vertical, fingertip at (0.42, +-0.32, 0.25) m, so that the
    # markers stay at least ~40 px inside both images for every head the
    # campaign draws (moved up to 0.1 m, turned 5 deg, focal x0.8-1.2).
    return [
        ArmConfig(
            name="iiwa_left",
            base_xy_yaw=[-0.15, 0.35, 0.0],
            q0=[-0.0445, 0.4449, -0.0076, -1.4133, -0.0003, 1.2663, 0.0],
            tool="package://push_servo/tools/pusher_tool_left.sdf",
        ),
        ArmConfig(
            name="iiwa_right",
            base_xy_yaw=[-0.15, -0.35, 0.0],
            q0=[0.0445, 0.4449, 0.0076, -1.4133, 0.0003, 1.2663, 0.0],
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
    start: list[float] = dc.field(default_factory=lambda: [0.52, 0.02, 93.0])
    goal: list[float] = dc.field(default_factory=lambda: [0.74, 0.0, 90.0])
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
class ZoomStep:
    """From ``time`` (s) the focal length ramps linearly over ``duration``
    (s) to ``focal_scale`` times the configured one."""

    time: float = 8.0
    duration: float = 1.0
    focal_scale: float = 0.9


@dc.dataclass
class StereoHeadConfig:
    """A stereo head looking at the table.

    The left camera sits at ``position`` and looks at ``look_at``; the right
    camera is ``baseline`` metres along the left camera's +x (image right).
    ``roll_deg`` turns the head about its optical axis. ``focal_px`` sets
    the focal length of both cameras in pixels (it overrides
    ``camera.focal``). ``camera`` carries the rest of the intrinsics and
    the rate (Drake's ``CameraConfig``; its pose fields are ignored).
    ``moves`` changes the head's pose during the run (P2 sec. III-F);
    ``zooms`` changes the focal length of both cameras (``ZoomCamera``).
    Neither is told to the controller.
    """

    position: list[float] = dc.field(default_factory=lambda: [1.30, 0, 1.35])
    look_at: list[float] = dc.field(default_factory=lambda: [0.50, 0, 0])
    roll_deg: float = 0.0
    baseline: float = 0.15
    focal_px: float = 560.0
    camera: CameraConfig = dc.field(default_factory=_default_camera)
    moves: list[HeadMove] = dc.field(default_factory=list)
    # A motorised zoom (both cameras): focal-length steps during the run.
    zooms: list[ZoomStep] = dc.field(default_factory=list)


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
    estimator's sliding window (at the camera rate). ``max_blind_time``:
    how long (s) after its last stereo fix a marker that neither image
    sees is still predicted from the arm's own motion (P2's J_s qdot
    prediction; ``StereoVisualSpace``), so that a short loss does not stop
    the arm; 0 holds the arm at once. 2 s covers the supervisor's wait for
    the marker (``park.view.VIEW_WAIT_S``, 0.5 s) and the retreat from the
    faces after it (0.75 s at ``approach_speed``).
    """

    rig_error: float = 0.05
    inertia_error: float = 0.2
    rotation_prior_error_deg: float = 10.0
    estimate_rotation: bool = True
    rotation_window: int = 40
    max_blind_time: float = 2.0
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
class OccluderConfig:
    """A grey panel in front of the stereo head during [start, stop) (s),
    hiding the box and the markers (feature loss, P2 sec. V)."""

    start: float = 0.0
    stop: float = 0.0
    size: list[float] = dc.field(default_factory=lambda: [0.5, 0.4])
    distance: float = 0.25


@dc.dataclass
class PerceptionConfig:
    """Where the controller's image features come from.

    ``mode``: ``rendered`` (the cameras render colour images and the
    controller's OpenCV systems detect the features in them) or
    ``projected`` (no rendering: the bench projects the true geometry
    through the true cameras, ``perception.projected_features``, a
    stand-in for the camera and the detection only; the controller still
    sees only pixels). ``pixel_noise_px``: the standard deviation (px) of
    the Gaussian noise added to every projected pixel coordinate; the
    default 0.1 px is the detectors' own error measured on rendered frames
    (0.07-0.15 px median, README "Projected features").
    """

    mode: str = "rendered"
    pixel_noise_px: float = 0.1


@dc.dataclass
class ParkConfig:
    """The parking task: P1's law and gains, the supervisor's geometry.

    Gains: P1 eq. (24)-(25) (image units: v in px/s) and eq. (65) ``k_e``.
    ``mu`` is the nominal fingertip-box friction the planner assumes (eq.
    59), ``delta_gamma_deg`` the pushing-point margin (eq. 60-61).
    Distances are metres in the controller's nominal 3-D reconstruction.
    The task ends when the image errors stay under ``rho_tol_px`` and
    ``phi_tol_deg`` for ``settle_time`` seconds; ``push-servo park`` stops
    after ``max_time`` simulated seconds at the latest.
    """

    k_rho: float = 0.25
    k_alpha: float = 1.4
    k_phi: float = 0.6
    # Below this image range (px) the law turns the box to the goal heading
    # (PolarGains.terminal_rho); 0 is P1's law throughout.
    terminal_rho_px: float = 10.0
    # The share of the law's turn the planner's rollout lets the box make
    # (rollout.simulate_rollout's turn_efficiency; 1: the pushers impose
    # it). Measured from the box's image against the law's command, in
    # one-second windows: 0.56-0.90 on pushes at P1's bound |omega| = v / r
    # (wide seeds 1019 and 1011, predicted parked with 1, ended 2-3 cm
    # beside their goals) and 0.64-0.74 with the law capped at 0.7 of the
    # bound (shipped seed 6672): the box turns less than asked anywhere,
    # not only where the inner pusher stands still.
    turn_efficiency: float = 0.7
    # P1 eq. (65) contact tracking. Off by default: with frictional contacts
    # that do not slip, the term drags the box sideways instead of sliding
    # the tool along the face (measured: ~15 deg of sideways drift).
    k_e: float = 0.0
    tracking_deadband: float = 0.005
    # Lower than the true 0.5 on purpose: the compliant, position-controlled
    # pushers hold a push direction only close to the face normal (with 0.3,
    # pushes 12-15 deg off the normal turned the box 18 deg in 1 s on its
    # own, or stalled).
    mu: float = 0.1
    delta_gamma_deg: float = 10.0
    max_push_speed_px: float = 40.0
    standoff: float = 0.06
    # How far above the box top the fingertips pass (m) on the way to a
    # contact, and rise to after a push or a turn (LIFT). The markers'
    # height then, above the top plane, is this plus the tool's marker
    # height above its fingertip (the markers at clearance themselves left
    # the fingertips 2.5 cm over the top: wide seed 1011's left tool swept
    # the box round 18 deg on its way to the next face).
    clearance: float = 0.10
    approach_speed: float = 0.15
    preload: float = 0.003
    # How far the pushers' desired points may lead their contacts (m): the
    # servo's force on a box that stands still grows with the lead. At
    # 0.01 the shipped box stuck and slipped in turn near the goal, where
    # the law's speed is low (seed 110: 2-4 N per tool against 5.9 N of
    # table friction), and 4 of 50 shipped development seeds ended 12-17
    # mm off, overdue.
    max_lead: float = 0.02
    max_side_lead: float = 0.03
    # Turn tracking: the commanded image heading advances by the law's
    # curvature omega / v times the box's measured forward progress; a lag
    # e (rad) of the box behind it advances each pusher by k_turn e r_x (its
    # lever arm), the lag counted at most max_turn_lag_deg.
    k_turn: float = 1.0
    max_turn_lag_deg: float = 6.0
    # Slip feedback (1/s): the box's sideways motion (along x_obj, measured
    # from the images, summed over the push) is taken back at k_slip times
    # its sum by both pushers (pushing.lateral_slip).
    k_slip: float = 1.0
    # The eq. (44) distance of |omega| <= v / r: "norm" (P1's ||r||) or
    # "lateral" (the pushers' lever arm about the motion direction).
    omega_lever: str = "lateral"
    # The point of P1's unicycle model: "centre" (G, P1) or "pushers" (the
    # midpoint of the two pushing points, which two pushers drive like a
    # differential drive; see control_law.reference_point).
    reference: str = "centre"
    fingertip_radius: float = 0.02
    rho_tol_px: float = 2.0
    phi_tol_deg: float = 1.0
    settle_time: float = 0.5
    # Give up (retreat, FAILED) when neither rho nor phi improves for this
    # long (s): the forward-only law has no room left.
    stall_time: float = 8.0
    # Progress, for the stall monitor: rho falling by this much (px) or
    # |phi| by this much (deg).
    stall_rho_px: float = 0.5
    stall_phi_deg: float = 0.2
    # Give up (FAILED) if the box and both markers are not all seen by then
    # (s of simulated time).
    wait_timeout: float = 5.0
    # A cap, not a budget: the supervisor's watchdogs end every episode
    # with a named outcome before it (the phases' timeouts, the stall
    # monitor, the push and turn budgets). Episodes of several moves take
    # 50-113 s; at 45 s, 11 of 20 feasible wide setups were cut off still
    # running.
    max_time: float = 120.0
    retreat: float = 0.06
    arm_side_cone_deg: float = 75.0
    # How far (in units of the image distance between the two markers) the
    # pushing points may both lie beyond the midpoint on one arm's side
    # (park.arms_side.arms_side_predicate); 0 leaves it unchecked.
    arm_max_cross: float = 0.1
    # Turn first (phase TURN, pushing.box_rotation): when the rollout says
    # one push cannot park the box (or the turn would be larger than
    # turn_above_deg), the arms first turn it in place with a
    # couple (pushes on the two faces that look towards them) by the planned
    # angle (to within turn_tol_deg), then plan the push.
    turn_first: bool = True
    # Turn until the motion axis points at the goal ("facing_goal",
    # alpha_bar = 0: one curve left for P1's law) or to the goal heading
    # ("goal_heading", phi_bar = 0).
    turn_to: str = "facing_goal"
    turn_tol_deg: float = 3.0
    # Also turn first when the turn would be larger than this (deg; 0:
    # only when the rollout says one push cannot park). A push that has to
    # turn the box a lot is where the inner pusher loses contact (README,
    # the parking campaign).
    turn_above_deg: float = 20.0
    # How far ahead of the box's heading the pushers carry their contact
    # points (deg), and how far into the faces they press (m).
    turn_lead_deg: float = 4.0
    turn_press: float = 0.002
    # The commanded turn's rate (deg/s).
    turn_rate_deg_s: float = 8.0
    # The end pusher's distance from its face's end (m); the other pushes
    # at the middle of its face.
    turn_corner_margin: float = 0.04
    # A straight move takes at least min_segment_time (s), and a move that
    # starts where the last one ended (ABOVE after LIFT, DOWN, CONTACT)
    # takes exactly that; the next starts segment_settle_time (s) after it
    # ends, so that the arms have caught up.
    min_segment_time: float = 0.5
    segment_settle_time: float = 0.3
    # Watchdogs. A move is blocked when, after its segment and settling, a
    # marker (as the controller triangulates it) is still farther than
    # approach_tolerance (m, nominal 3-D) from the segment's end for
    # approach_timeout (s). The features may be lost (the arms hold still)
    # for at most features_lost_timeout (s) at a time.
    approach_tolerance: float = 0.02
    approach_timeout: float = 2.0
    features_lost_timeout: float = 5.0


@dc.dataclass
class CampaignConfig:
    """The scenario distribution of ``push-servo campaign``: ``kind`` names
    a draw of ``push_servo.park.campaign.DISTRIBUTIONS``; the other fields
    are its parameters. ``default`` (issue 5): the box starts
    ``U[offset_m]`` from its goal on the arms' side (bearing within
    ``bearing_deg``), its yaw ``U[-yaw_deg, yaw_deg]`` off; the stereo head
    moves by up to ``head_shift_m`` (uniform in a ball), turns by up to
    ``head_turn_deg`` (and rolls by as much) and its focal length is
    scaled by ``U[focal_scale]``. ``wide`` (issue 14) draws heads, boxes,
    goals and faults over users' setups from its own ranges
    (``park.wide_distribution.WideRanges``; the other fields are unused);
    with ``feasible_only`` it also redraws a task that ideal pushers with
    the arms' reach cannot park (``park.ceiling``: the kinematic ceiling,
    79 of 103 wide draws), so that a campaign spends its episodes on tasks
    the arms can do. Each episode draws from its seed."""

    kind: str = "default"
    offset_m: list[float] = dc.field(default_factory=lambda: [0.10, 0.30])
    bearing_deg: float = 20.0
    yaw_deg: float = 45.0
    head_shift_m: float = 0.10
    head_turn_deg: float = 5.0
    focal_scale: list[float] = dc.field(default_factory=lambda: [0.8, 1.2])
    feasible_only: bool = False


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
    # Four cyan discs on the table (models/fiducials): static image points
    # from which the controller measures a zoom (TargetTransfer).
    fiducials: bool = False
    # A panel that hides the scene from the head for a while.
    occluder: OccluderConfig = dc.field(default_factory=OccluderConfig)
    perception: PerceptionConfig = dc.field(default_factory=PerceptionConfig)
    recording: RecordingConfig = dc.field(default_factory=RecordingConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    track: TrackConfig = dc.field(default_factory=TrackConfig)
    park: ParkConfig = dc.field(default_factory=ParkConfig)
    campaign: CampaignConfig = dc.field(default_factory=CampaignConfig)
    duration: float = 5.0
    seed: int = 0


def load_scenario(
    *,
    filename: str | Path | None = None,
    overrides: list[str] | None = None,
    run_key: str = "duration",
) -> Scenario:
    """Loads a scenario file (the default one if None) with overrides and
    checks it (``check_scenario``; ``run_key`` bounds the run)."""
    scenario = load_config(
        schema=Scenario,
        filename=DEFAULT_SCENARIO if filename is None else filename,
        overrides=overrides,
    )
    check_scenario(scenario=scenario, run_key=run_key)
    return scenario


_CHOICES = {
    "park.omega_lever": ("norm", "lateral"),
    "park.reference": ("centre", "pushers"),
    "park.turn_to": ("facing_goal", "goal_heading"),
    "perception.mode": ("rendered", "projected"),
}


def check_scenario(*, scenario: Scenario, run_key: str = "duration") -> None:
    """Raises ConfigError (one line naming the key) for a bad field: a
    value outside its choices, or any check of
    :func:`push_servo.scene.checks.check_fields` (lengths, signs, finite
    numbers, camera intrinsics, event times within ``run_key``, P1's gain
    conditions)."""
    for key, choices in _CHOICES.items():
        value = scenario
        for name in key.split("."):
            value = getattr(value, name, None)
        if value is not None and value not in choices:
            raise ConfigError(
                f"{key}: {value!r} is not one of {', '.join(choices)}"
            )
    check_fields(scenario=scenario, run_key=run_key)
