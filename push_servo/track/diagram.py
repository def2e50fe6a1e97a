"""The P2 tracking diagram: one iiwa tracks a circle through the stereo
head, with the adaptive visual torque controller (P2 sec. III-F).

Data flow: stereo head -> ToolFeatures (left, right) -> the arm's visual
servo (``control.visual_servo.AddVisualServo``: StereoVisualSpace, i.e.
triangulation, virtual cameras, online R_ClW -> adaptive torque
controller) -> plant. The desired path comes from DesiredVisualTrajectory.
"""

import dataclasses as dc

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.math import RotationMatrix
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from push_servo.control.adaptive_controller import (
    AdaptiveGains,
    AdaptiveVisualTorqueController,
)
from push_servo.control.nominal_arm import make_nominal_servo, true_R_ClB
from push_servo.control.visual_servo import SIDES, AddVisualServo
from push_servo.perception.projected_features import AddProjectedFeatures
from push_servo.perception.tool_features import ToolFeatures
from push_servo.scene.builder import AddMeshcat, AddScene
from push_servo.scene.scenario import Scenario
from push_servo.scene.stereo_head import (
    camera_configs,
    head_camera_poses,
    intrinsic_matrix,
)
from push_servo.stereo.rotation_estimator import RotationEstimatorParams
from push_servo.stereo.stereo_visual_space_system import StereoVisualSpace
from push_servo.stereo.visual_reference import (
    DesiredVisualTrajectory,
    circle_path,
)
from push_servo.track.sampled_pose import SampledPose

LOG_PERIOD = 0.01

# Parameters of the online rotation estimate (StereoVisualSpace, P2 eq. 15)
# used by the track diagram, with ``controller.rotation_window`` = 20 pairs
# in diagrams/track.yaml:
#
# - min_separation = 15 mm: a pair enters the window only 15 mm of tool
#   path after the previous one, so the window spans about 0.3 m of the
#   circle (1.5 rad) at any speed up to 2 rad/s (at 25 Hz the tool moves
#   4, 8 and 16 mm per frame at w = 0.5, 1, 2 rad/s). A window of a fixed
#   number of frames is too short at low speed (no fit: the points are
#   nearly collinear) and too long at high speed (the rig error's
#   distortion then leaves a residual of more than 1 cm);
# - min_pairs = 10, min_spread = 6 mm: a fit needs about 0.9 rad of the
#   circle (0.9 s at 1 rad/s);
# - max_residual = 15 mm: a consistent window leaves 2 to 8 mm (the 5 %
#   rig error distorts the triangulated points), while the first pair seen
#   after a head move leaves 2 to 3 cm, so the window is reset at once;
# - keep_on_reset = 1 keeps only that new pair: no pair of the old pose
#   survives to spoil, or reset again, the next fit.
ESTIMATOR_PARAMETERS = RotationEstimatorParams(
    min_separation=0.015,
    min_spread=0.006,
    min_pairs=10,
    max_residual=0.015,
    keep_on_reset=1,
)

# Gains of the controller (P2 eq. 20-27) in the track diagram: the
# defaults but K_1 = 20 (the integral of the visual error surface), which
# absorbs the velocity error of a wrong J_img estimate (a stale R_ClW after
# a head move, the rig error) four times faster than K_1 = 5: with
# synthetic features (and before the target was sampled with the frames)
# the error peaks after the two head moves fell from 6 and 9 mm to 3 and
# 4 mm. A larger K_p (8) made those peaks worse.
CONTROLLER_GAINS = AdaptiveGains(K_1=20.0)


@dc.dataclass
class TrackDiagram:
    diagram: Diagram
    scenario: Scenario
    plant: object
    arm: object
    controller: AdaptiveVisualTorqueController
    stereo: StereoVisualSpace
    logs: dict[str, VectorLogSink]
    visualizer: MeshcatVisualizer | None
    R_ClB_true0: RotationMatrix


def BuildTrackDiagram(
    *, scenario: Scenario, meshcat: Meshcat | None = None
) -> TrackDiagram:
    """Builds the tracking diagram for a one-arm scenario."""
    if len(scenario.arms) != 1:
        raise ValueError("the track scenario needs exactly one arm")
    rng = np.random.default_rng(scenario.seed)
    builder = DiagramBuilder()
    synthetic = scenario.track.synthetic_features
    scene_scenario = dc.replace(scenario, cameras_enabled=not synthetic)
    scene = AddScene(builder=builder, scenario=scene_scenario)
    plant = scene.plant
    (arm,) = scene.arms
    head = scenario.stereo_head
    left_config, _ = camera_configs(config=head)

    # --- What the controller is given: nominal models, no calibration. ----
    nominal = make_nominal_servo(scenario=scenario, rng=rng)
    (nominal_arm,) = nominal.arms
    rig, cameras = nominal.rig, nominal.cameras
    period, offset = nominal.camera_period, nominal.camera_offset
    # Ground truth used only to score.
    R_ClB_true0 = true_R_ClB(head=head, arm=arm.config)

    # --- P2 sec. II-III: the visual servo of the arm. ----------------------
    servo = AddVisualServo(
        builder,
        arm=nominal_arm,
        nominal=nominal,
        estimator=ESTIMATOR_PARAMETERS,
        gains=CONTROLLER_GAINS,
        with_enable=False,
    )
    for port in servo.state:
        builder.Connect(plant.get_state_output_port(arm.iiwa), port)
    builder.Connect(servo.tau, plant.get_actuation_input_port(arm.iiwa))

    # --- Features. ---------------------------------------------------------
    name = arm.config.name
    if synthetic:
        # A perfect marker detector: the true marker projected through the
        # true cameras (noise-free, in the K model's pixel convention like
        # the desired path), under the detector's validity rules.
        for side in SIDES:
            features = AddProjectedFeatures(
                builder=builder,
                scene=scene,
                scenario=scenario,
                side=side,
                period=period,
                offset=offset,
                pixel_noise_px=0.0,
                render_offset_px=(0.0, 0.0),
            )
            builder.Connect(
                features.GetOutputPort(f"{name}_marker"), servo.pixel[side]
            )
            builder.Connect(
                features.GetOutputPort(f"{name}_marker_valid"),
                servo.pixel_valid[side],
            )
    else:
        for side in SIDES:
            features = builder.AddSystem(
                ToolFeatures(names=[name], period=period, offset=offset)
            )
            features.set_name(f"{side}_tool_features")
            builder.Connect(scene.images[side], features.get_input_port())
            builder.Connect(
                features.GetOutputPort(f"{name}_marker"), servo.pixel[side]
            )
            builder.Connect(
                features.GetOutputPort(f"{name}_marker_valid"),
                servo.pixel_valid[side],
            )

    # --- The task: the circle, seen through the true head. -----------------
    p_Wd_world = circle_path(
        centre=scenario.track.centre,
        radius=scenario.track.radius,
        omega=scenario.track.omega,
    )
    reference = builder.AddSystem(
        DesiredVisualTrajectory(
            path=p_Wd_world,
            X_LR=head_camera_poses(baseline=head.baseline)["right"],
            K_true=intrinsic_matrix(camera=left_config),
            rig=rig,
            cameras=cameras,
        )
    )
    reference.set_name("desired_visual_trajectory")
    # The target in the images changes with the first image from a new head
    # pose (see sampled_pose.py): the head pose is sampled like the cameras.
    head_sampled = builder.AddSystem(SampledPose(period=period, offset=offset))
    head_sampled.set_name("head_pose_at_frames")
    builder.Connect(
        scene.head_mount.GetOutputPort("X_WH"), head_sampled.get_input_port()
    )
    builder.Connect(head_sampled.get_output_port(), reference.get_input_port())

    builder.Connect(reference.GetOutputPort("X_sd"), servo.X_sd)
    builder.Connect(reference.GetOutputPort("Xdot_sd"), servo.Xdot_sd)

    logs = {}
    for key, port in {
        "arm_state": plant.get_state_output_port(arm.iiwa),
        "X_s": servo.X_s,
        "valid": servo.valid,
        "R_ClW": servo.R_ClW,
        "X_sd": reference.GetOutputPort("X_sd"),
        "p_Wd": reference.GetOutputPort("p_Wd"),
        "tau": servo.tau,
    }.items():
        logs[key] = LogVectorOutput(port, builder, LOG_PERIOD)
        logs[key].set_name(f"log_{key}")

    visualizer = None
    if meshcat is not None:
        visualizer = AddMeshcat(
            builder=builder, scene=scene, scenario=scenario, meshcat=meshcat
        )
    diagram = builder.Build()
    diagram.set_name("push_servo_track")
    return TrackDiagram(
        diagram=diagram,
        scenario=scenario,
        plant=plant,
        arm=arm,
        controller=servo.controller,
        stereo=servo.stereo,
        logs=logs,
        visualizer=visualizer,
        R_ClB_true0=R_ClB_true0,
    )
