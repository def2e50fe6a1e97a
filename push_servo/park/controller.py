"""The parking controller: one sub-diagram behind the uncalibrated boundary.

Its input ports are exactly what a robot on a real bench would have: the two
colour images and the arms' joint states. Its construction takes the target
image (rendered once, the box at its goal) and the nominal models
(:class:`NominalModels`: the stereo rig off by a configurable error, the
arms' kinematics with inertial parameters off by a configurable error, the
box's rough size, a rough guess of the head's orientation). Nothing else
crosses the boundary; ``tests/park/test_park_boundary.py`` asserts it.

Inside (docs/architecture.md): BoxFeatures and ToolFeatures on both
images -> PushSupervisor (plan, phases) with PolarController (P1 eq. 6,
24-25, 42-44) and PusherAllocation (P1 eq. 5, 65-67) -> per arm, the
visual servo of ``control.visual_servo.AddVisualServo``:
ToolPointKinematics + StereoVisualSpace (P2 sec. II, eq. 15) ->
AdaptiveVisualTorqueController (P2 sec. III) -> torques.
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.sensors import ImageRgba8U

from push_servo.config_io import ConfigError
from push_servo.control.nominal_arm import NominalServo
from push_servo.control.visual_servo import SIDES, AddVisualServo
from push_servo.park.phases import SupervisorModels, polar_gains
from push_servo.park.supervisor import PushSupervisor
from push_servo.perception.box_detection import (
    BoxDetectionParams,
    detect_box_top,
)
from push_servo.perception.box_features import BoxFeatures
from push_servo.perception.fiducials import TargetTransfer, detect_fiducials
from push_servo.perception.tool_features import ToolFeatures
from push_servo.pushing.polar_controller import PolarController
from push_servo.pushing.pusher_allocation import PusherAllocation
from push_servo.scene.box_model import patch_square_in_face
from push_servo.scene.scenario import ParkConfig


@dc.dataclass
class NominalModels(NominalServo):
    """Everything the controller is given instead of calibration: the
    visual servo's nominal models (``NominalServo``) and the box's rough
    top-face size."""

    box_size: tuple[float, float]


class TargetNotFound(ConfigError):
    """The target image does not show the box top (an impossible goal)."""


def box_detection_params(*, box_size) -> BoxDetectionParams:
    """Detector parameters for a box of the given nominal top-face size
    (where its corner patch is)."""
    return dc.replace(
        BoxDetectionParams(),
        patch_square_in_face=patch_square_in_face(size=box_size),
    )


def target_corners(
    *, target_image: ImageRgba8U, box_size=(0.40, 0.30)
) -> np.ndarray:
    """The ordered box-top corners in the target image."""
    rgb = np.asarray(target_image.data)[:, :, :3]
    detection = detect_box_top(
        rgb=rgb, params=box_detection_params(box_size=box_size)
    )
    if not detection.valid:
        raise TargetNotFound(
            "the goal pose does not put the box top in view of the left "
            f"camera ({detection.reason})"
        )
    return detection.corners


def BuildParkController(
    *,
    target_image: ImageRgba8U,
    nominal: NominalModels,
    config: ParkConfig,
) -> Diagram:
    """The controller sub-diagram (see the module docstring).

    Input ports: ``left_image``, ``right_image``, ``{arm}_state``.
    Output ports: ``{arm}_torque``, and for logs and plots ``phase``,
    ``outcome``,
    ``polar_state``, ``object_velocity``, ``pushing_points``, ``plan``,
    ``box_corners``, ``{arm}_marker`` (left image), ``{arm}_X_s``,
    ``{arm}_X_sd``, ``{arm}_R_ClB`` (the rotation estimate).
    """
    builder = DiagramBuilder()
    names = [arm.name for arm in nominal.arms]
    period, offset = nominal.camera_period, nominal.camera_offset

    box, tools, image_ports = {}, {}, {}
    for side in SIDES:
        box[side] = builder.AddSystem(
            BoxFeatures(
                period=period,
                offset=offset,
                params=box_detection_params(box_size=nominal.box_size),
            )
        )
        box[side].set_name(f"{side}_box_features")
        tools[side] = builder.AddSystem(
            ToolFeatures(names=names, period=period, offset=offset)
        )
        tools[side].set_name(f"{side}_tool_features")
        image = builder.ExportInput(box[side].get_input_port(), f"{side}_image")
        builder.ConnectInput(image, tools[side].get_input_port())
        image_ports[side] = image

    corners_T = target_corners(
        target_image=target_image, box_size=nominal.box_size
    )
    polar = builder.AddSystem(
        PolarController(
            gains=polar_gains(config),
            box_size=nominal.box_size,
            lever=config.omega_lever,
            reference=config.reference,
        )
    )
    builder.Connect(
        box["left"].GetOutputPort("corners"), polar.GetInputPort("box_corners")
    )
    builder.Connect(
        box["left"].GetOutputPort("valid"), polar.GetInputPort("box_valid")
    )

    allocation = builder.AddSystem(
        PusherAllocation(
            k_e=config.k_e,
            box_size=nominal.box_size,
            tracking_deadband=config.tracking_deadband,
            reference=config.reference,
        )
    )
    builder.Connect(
        box["left"].GetOutputPort("corners"),
        allocation.GetInputPort("box_corners"),
    )
    for name in ("object_velocity", "object_frame", "pushing_points"):
        builder.Connect(
            polar.GetOutputPort(name), allocation.GetInputPort(name)
        )

    supervisor = builder.AddSystem(
        PushSupervisor(
            arms=tuple(names),
            models=SupervisorModels(
                rig=nominal.rig,
                cameras=nominal.cameras,
                target_corners=corners_T,
                box_size=nominal.box_size,
            ),
            config=config,
            period=period,
            offset=offset + 0.002,
        )
    )
    for side in SIDES:
        builder.Connect(
            box[side].GetOutputPort("corners"),
            supervisor.GetInputPort(f"box_corners_{side}"),
        )
        builder.Connect(
            box[side].GetOutputPort("valid"),
            supervisor.GetInputPort(f"box_valid_{side}"),
        )
        builder.Connect(
            supervisor.GetOutputPort(f"tool_{side}"),
            allocation.GetInputPort(f"tool_{side}"),
        )
        builder.Connect(
            allocation.GetOutputPort(f"tool_velocity_{side}"),
            supervisor.GetInputPort(f"tool_velocity_{side}"),
        )
    # A zoom: static fiducials seen in the target image give the map of the
    # target into the current image (perception.fiducials).
    fiducials_T = detect_fiducials(rgb=np.asarray(target_image.data)[:, :, :3])
    if fiducials_T is not None:
        transfer = builder.AddSystem(
            TargetTransfer(
                target_fiducials=fiducials_T, period=period, offset=offset
            )
        )
        builder.ConnectInput(image_ports["left"], transfer.get_input_port())
        builder.Connect(
            transfer.GetOutputPort("H_CT"),
            supervisor.GetInputPort("target_transfer"),
        )
    # The goal in the current image (mapped through a zoom).
    builder.Connect(
        supervisor.GetOutputPort("target_corners"),
        polar.GetInputPort("target_corners"),
    )
    for name in ("polar_state", "object_velocity", "object_frame"):
        builder.Connect(
            polar.GetOutputPort(name), supervisor.GetInputPort(name)
        )
    builder.Connect(
        supervisor.GetOutputPort("plan"), polar.GetInputPort("plan")
    )
    builder.Connect(
        supervisor.GetOutputPort("plan"), allocation.GetInputPort("plan")
    )

    for arm in nominal.arms:
        n = arm.name
        servo = AddVisualServo(builder, arm=arm, nominal=nominal)
        for side in SIDES:
            builder.Connect(
                tools[side].GetOutputPort(f"{n}_marker_valid"),
                servo.pixel_valid[side],
            )
        state = builder.ExportInput(servo.state[0], f"{n}_state")
        for port in servo.state[1:]:
            builder.ConnectInput(state, port)
        for side in SIDES:
            builder.Connect(
                tools[side].GetOutputPort(f"{n}_marker"), servo.pixel[side]
            )
        builder.Connect(
            tools["left"].GetOutputPort(f"{n}_marker"),
            supervisor.GetInputPort(f"{n}_marker_pixel"),
        )
        builder.Connect(
            servo.marker_valid, supervisor.GetInputPort(f"{n}_marker_valid")
        )
        builder.Connect(servo.p_ClT, supervisor.GetInputPort(f"{n}_p_ClT"))
        builder.Connect(supervisor.GetOutputPort(f"{n}_enable"), servo.enable)
        builder.Connect(supervisor.GetOutputPort(f"{n}_X_sd"), servo.X_sd)
        builder.Connect(supervisor.GetOutputPort(f"{n}_Xdot_sd"), servo.Xdot_sd)
        builder.ExportOutput(servo.tau, f"{n}_torque")
        builder.ExportOutput(
            tools["left"].GetOutputPort(f"{n}_marker"), f"{n}_marker"
        )
        builder.ExportOutput(servo.X_s, f"{n}_X_s")
        builder.ExportOutput(supervisor.GetOutputPort(f"{n}_X_sd"), f"{n}_X_sd")
        builder.ExportOutput(servo.R_ClW, f"{n}_R_ClB")

    builder.ExportOutput(supervisor.GetOutputPort("phase"), "phase")
    builder.ExportOutput(supervisor.GetOutputPort("outcome"), "outcome")
    for name in ("polar_state", "object_velocity", "pushing_points"):
        builder.ExportOutput(polar.GetOutputPort(name), name)
    builder.ExportOutput(supervisor.GetOutputPort("plan"), "plan")
    builder.ExportOutput(supervisor.GetOutputPort("prediction"), "prediction")
    builder.ExportOutput(box["left"].GetOutputPort("corners"), "box_corners")
    diagram = builder.Build()
    diagram.set_name("park_controller")
    return diagram
