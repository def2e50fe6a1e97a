"""The parking controller: one sub-diagram behind the uncalibrated boundary.

Its input ports are exactly what a robot on a real bench would have: the two
colour images and the arms' joint states (``inputs="images"``), or, with
``inputs="features"`` (``perception.mode: projected``), the pixels the
feature systems would have found in those images instead of the images.
Its construction takes the target (:class:`TargetFeatures`: the box's
corners, and the fiducials, in the image of the box at its goal) and the
nominal models (:class:`NominalModels`: the stereo rig off by a
configurable error, the arms' kinematics with inertial parameters off by a
configurable error, the box's rough size, a rough guess of the head's
orientation). Nothing else crosses the boundary;
``tests/park/test_park_boundary.py`` asserts it.

Inside (docs/architecture.md): BoxFeatures and ToolFeatures on both
images (or the feature inputs), the left box through BoxContactTracker
(predicted from the pushers while hidden in contact) -> PushSupervisor
(plan, phases) with
PolarController (P1 eq. 6, 24-25, 42-44) and PusherAllocation (P1 eq. 5,
65-67) -> per arm, the visual servo of
``control.visual_servo.AddVisualServo``:
ToolPointKinematics + StereoVisualSpace (P2 sec. II, eq. 15) ->
AdaptiveVisualTorqueController (P2 sec. III) -> torques.
"""

import dataclasses as dc

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import Demultiplexer, Multiplexer, PassThrough

from push_servo.control.adaptive_law import AdaptiveGains
from push_servo.control.arm_clearance import ArmClearance
from push_servo.control.nominal_arm import NominalServo
from push_servo.control.tool_lean import ToolLean
from push_servo.control.visual_servo import SIDES, AddVisualServo
from push_servo.park.phases import (
    MOVES,
    TOUCHING,
    SupervisorModels,
    polar_gains,
)
from push_servo.park.supervisor import PushSupervisor
from push_servo.park.target import TargetFeatures, box_detection_params
from push_servo.park.top_plane import push_height
from push_servo.perception.box_features import BoxFeatures
from push_servo.perception.box_tracker import BoxContactTracker
from push_servo.perception.fiducials import TargetTransfer
from push_servo.perception.tool_features import ToolFeatures
from push_servo.pushing.polar_controller import PolarController
from push_servo.pushing.pusher_allocation import PusherAllocation
from push_servo.scene.parsing import MakeParser
from push_servo.scene.scenario import ParkConfig


@dc.dataclass
class NominalModels(NominalServo):
    """Everything the controller is given instead of calibration: the
    visual servo's nominal models (``NominalServo``) and the box's rough
    top-face size and height."""

    box_size: tuple[float, float]
    box_height: float
    image_size: tuple = ()
    """The cameras' image (width, height), as they deliver it."""


FLOOR_CLEARANCE_M = 0.01
"""How far over the table the fingertips stay, whatever the waypoints ask
(``AdaptiveGains.floor_height``: the marker ``marker_above_fingertip``
plus the fingertip's radius plus this over the arms' base plane)."""


def marker_above_fingertip(*, plant) -> float:
    """The distance (m, to a micrometre) from the tool's fingertip centre
    to its marker, in the nominal arm's tool model (both frames fixed in
    the tool body)."""
    p = [
        plant.GetFrameByName(name).GetFixedPoseInBodyFrame().translation()
        for name in ("marker", "fingertip")
    ]
    return round(float(np.linalg.norm(p[0] - p[1])), 6)


def marker_radius(*, tool_url: str) -> float:
    """The radius (m) of the marker sphere (``marker_visual``) of the tool
    model at ``tool_url``."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    MakeParser(plant=plant).AddModels(url=tool_url)
    inspector = scene_graph.model_inspector()
    for geometry in inspector.GetAllGeometryIds():
        if inspector.GetName(geometry).endswith("marker_visual"):
            return float(inspector.GetShape(geometry).radius())
    raise ValueError(f"the tool model {tool_url} has no marker_visual")


INPUTS = ("images", "features")


def feature_input_names(*, arms, fiducials: bool) -> list[tuple[str, int]]:
    """(name, size) of the controller's feature input ports with
    ``inputs="features"``: per camera side the box's ``corners`` and
    ``valid`` and each arm's marker, and the left fiducials."""
    names = []
    for side in SIDES:
        names += [(f"{side}_box_corners", 8), (f"{side}_box_valid", 1)]
        for arm in arms:
            names += [
                (f"{side}_{arm}_marker", 2),
                (f"{side}_{arm}_marker_valid", 1),
            ]
    if fiducials:
        names += [("left_fiducials", 8), ("left_fiducials_valid", 1)]
    return names


def _add_feature_sources(
    builder: DiagramBuilder,
    *,
    inputs: str,
    names: list[str],
    nominal: NominalModels,
    fiducials: bool,
) -> tuple[dict[str, OutputPort], object]:
    """The features the controller works from, by feature input name
    (``feature_input_names``), and the left image's input index (None
    with ``inputs="features"``).

    ``images``: BoxFeatures and ToolFeatures on the exported
    ``{side}_image`` inputs. ``features``: each feature input is exported
    through a ``PassThrough`` (named ``{input}_input``), so the rest of
    the controller is wired the same way in both modes.
    """
    period, offset = nominal.camera_period, nominal.camera_offset
    ports, left_image = {}, None
    if inputs == "features":
        for name, size in feature_input_names(arms=names, fiducials=fiducials):
            source = builder.AddSystem(PassThrough(vector_size=size))
            source.set_name(f"{name}_input")
            builder.ExportInput(source.get_input_port(), name)
            ports[name] = source.get_output_port()
        return ports, None
    for side in SIDES:
        box = builder.AddSystem(
            BoxFeatures(
                period=period,
                offset=offset,
                params=box_detection_params(box_size=nominal.box_size),
            )
        )
        box.set_name(f"{side}_box_features")
        tools = builder.AddSystem(
            ToolFeatures(names=names, period=period, offset=offset)
        )
        tools.set_name(f"{side}_tool_features")
        image = builder.ExportInput(box.get_input_port(), f"{side}_image")
        builder.ConnectInput(image, tools.get_input_port())
        if side == "left":
            left_image = image
        ports[f"{side}_box_corners"] = box.GetOutputPort("corners")
        ports[f"{side}_box_valid"] = box.GetOutputPort("valid")
        for arm in names:
            for suffix in ("marker", "marker_valid"):
                ports[f"{side}_{arm}_{suffix}"] = tools.GetOutputPort(
                    f"{arm}_{suffix}"
                )
    return ports, left_image


def _add_box_tracker(builder, *, feature, names, nominal):
    """``BoxContactTracker`` on the left box features; ``feature``'s left
    box entries become its outputs (what the rest of the controller reads).
    Its ``phase`` input is left to connect."""
    tracker = builder.AddSystem(
        BoxContactTracker(
            box_size=nominal.box_size,
            period=nominal.camera_period,
            offset=nominal.camera_offset + 0.001,
            contact_phases=TOUCHING,
            approach_phases=MOVES,
        )
    )
    builder.Connect(
        feature["left_box_corners"], tracker.GetInputPort("box_corners")
    )
    builder.Connect(
        feature["left_box_valid"], tracker.GetInputPort("box_valid")
    )
    pixels = builder.AddSystem(Multiplexer([2] * len(names)))
    pixels.set_name("tracker_markers")
    valid = builder.AddSystem(Multiplexer([1] * (2 * len(names))))
    valid.set_name("tracker_markers_valid")
    for i, arm in enumerate(names):
        builder.Connect(feature[f"left_{arm}_marker"], pixels.get_input_port(i))
        for j, side in enumerate(SIDES):
            builder.Connect(
                feature[f"{side}_{arm}_marker_valid"],
                valid.get_input_port(2 * i + j),
            )
    builder.Connect(pixels.get_output_port(), tracker.GetInputPort("markers"))
    builder.Connect(
        valid.get_output_port(), tracker.GetInputPort("markers_valid")
    )
    feature["left_box_corners"] = tracker.GetOutputPort("box_corners")
    feature["left_box_valid"] = tracker.GetOutputPort("box_valid")
    return tracker


def BuildParkController(
    *,
    target: TargetFeatures,
    nominal: NominalModels,
    config: ParkConfig,
    inputs: str = "images",
) -> Diagram:
    """The controller sub-diagram (see the module docstring).

    Input ports: ``left_image``, ``right_image`` (``inputs="images"``) or
    the feature inputs of :func:`feature_input_names` (``inputs=
    "features"``: ``{side}_box_corners``, ``{side}_box_valid``,
    ``{side}_{arm}_marker``, ``{side}_{arm}_marker_valid``, and with
    target fiducials ``left_fiducials``, ``left_fiducials_valid``); and
    ``{arm}_state``.
    Output ports: ``{arm}_torque``, and for logs and plots ``phase``,
    ``outcome``,
    ``polar_state``, ``object_velocity``, ``pushing_points``, ``plan``,
    ``box_corners``, ``{arm}_marker`` (left image), ``{arm}_X_s``,
    ``{arm}_X_sd``, ``{arm}_R_ClB`` (the rotation estimate).
    """
    if inputs not in INPUTS:
        raise ValueError(f"inputs must be one of {INPUTS}, not {inputs!r}")
    builder = DiagramBuilder()
    names = [arm.name for arm in nominal.arms]
    period, offset = nominal.camera_period, nominal.camera_offset
    with_fiducials = target.fiducials is not None
    feature, left_image = _add_feature_sources(
        builder,
        inputs=inputs,
        names=names,
        nominal=nominal,
        fiducials=with_fiducials,
    )
    corners_T = np.asarray(target.corners, float).reshape(4, 2)
    tracker = _add_box_tracker(
        builder, feature=feature, names=names, nominal=nominal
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
        feature["left_box_corners"], polar.GetInputPort("box_corners")
    )
    builder.Connect(feature["left_box_valid"], polar.GetInputPort("box_valid"))

    allocation = builder.AddSystem(
        PusherAllocation(
            k_e=config.k_e,
            box_size=nominal.box_size,
            tracking_deadband=config.tracking_deadband,
            reference=config.reference,
        )
    )
    builder.Connect(
        feature["left_box_corners"], allocation.GetInputPort("box_corners")
    )
    for name in ("object_velocity", "object_frame", "pushing_points"):
        builder.Connect(
            polar.GetOutputPort(name), allocation.GetInputPort(name)
        )

    d_mt = marker_above_fingertip(plant=nominal.arms[0].plant)
    supervisor = builder.AddSystem(
        PushSupervisor(
            arms=tuple(names),
            models=SupervisorModels(
                rig=nominal.rig,
                cameras=nominal.cameras,
                target_corners=corners_T,
                box_size=nominal.box_size,
                marker_above_fingertip=d_mt,
                push_height=push_height(
                    box_height=nominal.box_height,
                    marker_above_fingertip=d_mt,
                ),
                X_WB=tuple(arm.X_WB for arm in nominal.arms),
                image_size=tuple(nominal.image_size),
                marker_radius=0.0
                if nominal.arms[0].cell is None
                else marker_radius(tool_url=nominal.arms[0].cell.tool),
            ),
            config=config,
            period=period,
            offset=offset + 0.002,
        )
    )
    builder.Connect(
        supervisor.GetOutputPort("phase"), tracker.GetInputPort("phase")
    )
    for side in SIDES:
        builder.Connect(
            feature[f"{side}_box_corners"],
            supervisor.GetInputPort(f"box_corners_{side}"),
        )
        builder.Connect(
            feature[f"{side}_box_valid"],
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
    if with_fiducials:
        transfer = builder.AddSystem(
            TargetTransfer(
                target_fiducials=target.fiducials,
                period=period,
                offset=offset,
                pixels=left_image is None,
            )
        )
        if left_image is None:
            for name in ("fiducials", "fiducials_valid"):
                builder.Connect(
                    feature[f"left_{name}"], transfer.GetInputPort(name)
                )
        else:
            builder.ConnectInput(left_image, transfer.get_input_port())
        for name, into in (
            ("H_CT", "target_transfer"),
            ("fiducials_seen", "fiducials_seen"),
        ):
            builder.Connect(
                transfer.GetOutputPort(name), supervisor.GetInputPort(into)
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

    lean = clearance = None
    if len(nominal.arms) == 2:
        clearance = builder.AddSystem(
            ArmClearance(
                arms=[a.cell for a in nominal.arms],
                period=period,
                offset=offset,
            )
        )
        lean = builder.AddSystem(
            ToolLean(
                arms=tuple(a.name for a in nominal.arms),
                full_axes=[a.tool_axis_B for a in nominal.arms],
            )
        )
        builder.Connect(
            clearance.GetOutputPort("clearance"),
            lean.GetInputPort("clearance"),
        )
        builder.Connect(
            clearance.GetOutputPort("clearance"),
            supervisor.GetInputPort("arms_clearance"),
        )
        builder.Connect(
            clearance.GetOutputPort("closing"),
            supervisor.GetInputPort("arms_closing"),
        )
    for arm in nominal.arms:
        n = arm.name
        servo = AddVisualServo(
            builder,
            arm=arm,
            nominal=nominal,
            gains=AdaptiveGains(
                floor_height=d_mt + config.fingertip_radius + FLOOR_CLEARANCE_M
            ),
        )
        if lean is not None:
            builder.Connect(servo.p_ClT, lean.GetInputPort(f"{n}_p_ClT"))
            builder.Connect(lean.GetOutputPort(f"{n}_z_des"), servo.z_des)
        for side in SIDES:
            builder.Connect(
                feature[f"{side}_{n}_marker_valid"], servo.pixel_valid[side]
            )
        state = builder.ExportInput(servo.state[0], f"{n}_state")
        for port in servo.state[1:]:
            builder.ConnectInput(state, port)
        if clearance is not None:
            builder.ConnectInput(state, clearance.GetInputPort(f"{n}_state"))
        for side in SIDES:
            builder.Connect(feature[f"{side}_{n}_marker"], servo.pixel[side])
        builder.Connect(
            servo.left_pixel, supervisor.GetInputPort(f"{n}_marker_pixel")
        )
        builder.Connect(
            servo.marker_valid, supervisor.GetInputPort(f"{n}_marker_valid")
        )
        builder.Connect(
            servo.marker_seen, supervisor.GetInputPort(f"{n}_marker_seen")
        )
        builder.Connect(servo.p_ClT, supervisor.GetInputPort(f"{n}_p_ClT"))
        builder.Connect(servo.R_ClW, supervisor.GetInputPort(f"{n}_R_ClB"))
        builder.Connect(
            servo.kinematics.get_output_port(),
            supervisor.GetInputPort(f"{n}_p_BT"),
        )
        builder.Connect(supervisor.GetOutputPort(f"{n}_enable"), servo.enable)
        # The supervisor's (X_sd, Xdot_sd), split in C++: one Python
        # evaluation per tick for both.
        desired = builder.AddSystem(Demultiplexer([3, 3]))
        desired.set_name(f"{n}_desired")
        builder.Connect(
            supervisor.GetOutputPort(f"{n}_desired"), desired.get_input_port()
        )
        builder.Connect(desired.get_output_port(0), servo.X_sd)
        builder.Connect(desired.get_output_port(1), servo.Xdot_sd)
        builder.ExportOutput(servo.tau, f"{n}_torque")
        builder.ExportOutput(feature[f"left_{n}_marker"], f"{n}_marker")
        builder.ExportOutput(servo.X_s, f"{n}_X_s")
        builder.ExportOutput(desired.get_output_port(0), f"{n}_X_sd")
        builder.ExportOutput(servo.R_ClW, f"{n}_R_ClB")

    builder.ExportOutput(supervisor.GetOutputPort("phase"), "phase")
    builder.ExportOutput(supervisor.GetOutputPort("outcome"), "outcome")
    for name in ("polar_state", "object_velocity", "pushing_points"):
        builder.ExportOutput(polar.GetOutputPort(name), name)
    builder.ExportOutput(supervisor.GetOutputPort("plan"), "plan")
    builder.ExportOutput(supervisor.GetOutputPort("prediction"), "prediction")
    builder.ExportOutput(feature["left_box_corners"], "box_corners")
    diagram = builder.Build()
    diagram.set_name("park_controller")
    return diagram
