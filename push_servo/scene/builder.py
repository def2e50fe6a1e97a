"""Builds the push_servo scene: plant, arms, tools, table, box, stereo head.

:func:`AddScene` adds the physical world and the cameras to a
``DiagramBuilder`` and returns the handles a controller needs;
:func:`BuildSceneDiagram` completes it with a joint-level holding controller
for each arm and an optional Meshcat visualizer, the backbone diagram that
``push-servo scene`` simulates.
"""

import dataclasses as dc

import numpy as np
from pydrake.geometry import (
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    Role,
    RoleAssign,
    SceneGraph,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import ConstantVectorSource

from push_servo.scene.box_model import box_sdf
from push_servo.scene.occluder import Occluder
from push_servo.scene.parsing import MakeParser
from push_servo.scene.scenario import ArmConfig, Scenario
from push_servo.scene.stereo_head import AddStereoHead
from push_servo.scene.stereo_head_mount import StereoHeadMount

IIWA_URL = "package://push_servo/iiwa14/iiwa14.sdf"
TABLE_URL = "package://push_servo/table/table.sdf"
FIDUCIALS_URL = "package://push_servo/fiducials/fiducials.sdf"
NUM_ARM_JOINTS = 7


@dc.dataclass
class Arm:
    """Handles to one arm in the plant."""

    config: ArmConfig
    iiwa: ModelInstanceIndex
    tool: ModelInstanceIndex


@dc.dataclass
class Scene:
    """What :func:`AddScene` put in the builder."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    arms: list[Arm]
    box: ModelInstanceIndex | None
    images: dict[str, OutputPort]
    head_mount: StereoHeadMount


def X_WBase(*, xy_yaw: list[float]) -> RigidTransform:
    """The pose of a planar (x, y, yaw_deg) triple at table height."""
    x, y, yaw_deg = xy_yaw
    return RigidTransform(RollPitchYaw(0, 0, np.deg2rad(yaw_deg)), [x, y, 0])


def X_WBox(*, xy_yaw: list[float], height: float) -> RigidTransform:
    """The pose of the box centre resting on the table at (x, y, yaw_deg)."""
    X = X_WBase(xy_yaw=xy_yaw)
    return RigidTransform(X.rotation(), X.translation() + [0, 0, height / 2])


def table_and_tip_friction(
    *, mu_table: float, mu_fingertip: float
) -> tuple[float, float, float]:
    """Per-geometry friction (box, table, fingertip) that Drake's rule
    mu = 2 a b / (a + b) turns into the requested pair coefficients."""
    mu_box = max(mu_table, mu_fingertip)

    def other(mu_pair: float) -> float:
        return mu_pair * mu_box / (2 * mu_box - mu_pair)

    return mu_box, other(mu_table), other(mu_fingertip)


def _set_friction(
    *, plant: MultibodyPlant, scene_graph: SceneGraph, body, mu: float
) -> None:
    inspector = scene_graph.model_inspector()
    for geometry_id in plant.GetCollisionGeometriesForBody(body):
        props = ProximityProperties(
            inspector.GetProximityProperties(geometry_id)
        )
        friction = CoulombFriction(mu, mu)
        if props.HasProperty("material", "coulomb_friction"):
            props.UpdateProperty("material", "coulomb_friction", friction)
        else:
            props.AddProperty("material", "coulomb_friction", friction)
        scene_graph.AssignRole(
            plant.get_source_id(), geometry_id, props, RoleAssign.kReplace
        )


def AddArm(
    *, plant: MultibodyPlant, config: ArmConfig, X_WB: RigidTransform
) -> Arm:
    """Adds one iiwa named ``config.name`` with its tool ``config.tool``
    welded to its flange, its base ``iiwa_link_0`` welded at ``X_WB``."""
    parser = MakeParser(plant=plant)
    (iiwa,) = parser.AddModels(url=IIWA_URL)
    plant.RenameModelInstance(iiwa, config.name)
    (tool,) = parser.AddModels(url=config.tool)
    plant.RenameModelInstance(tool, f"{config.name}_tool")
    plant.WeldFrames(
        plant.world_frame(),
        plant.GetFrameByName("iiwa_link_0", iiwa),
        X_WB,
    )
    plant.WeldFrames(
        plant.GetFrameByName("iiwa_flange", iiwa),
        plant.GetFrameByName("tool_body", tool),
        RigidTransform(),
    )
    return Arm(config=config, iiwa=iiwa, tool=tool)


def AddScene(*, builder: DiagramBuilder, scenario: Scenario) -> Scene:
    """Adds the plant, the scene and (if enabled) the stereo head."""
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    parser = MakeParser(plant=plant)
    (table,) = parser.AddModels(url=TABLE_URL)
    plant.WeldFrames(
        plant.world_frame(), plant.GetFrameByName("table_top", table)
    )
    if scenario.fiducials:
        (fiducials,) = parser.AddModels(url=FIDUCIALS_URL)
        plant.WeldFrames(
            plant.world_frame(), plant.GetFrameByName("fiducials", fiducials)
        )
    # The box is rendered from the template behind models/box/box.sdf, so
    # that a scenario can change its size and mass.
    box = None
    if scenario.box.enabled:
        (box,) = parser.AddModelsFromString(
            box_sdf(size=scenario.box.size, mass=scenario.box.mass), "sdf"
        )
    arms = [
        AddArm(plant=plant, config=arm, X_WB=X_WBase(xy_yaw=arm.base_xy_yaw))
        for arm in scenario.arms
    ]

    mu_box, mu_table, mu_tip = table_and_tip_friction(
        mu_table=scenario.box.mu_table, mu_fingertip=scenario.box.mu_fingertip
    )
    frictions = [(plant.GetBodyByName("table_top", table), mu_table)] + [
        (plant.GetBodyByName("tool_body", arm.tool), mu_tip) for arm in arms
    ]
    if box is not None:
        frictions.append((plant.GetBodyByName("box", box), mu_box))
    for body, mu in frictions:
        _set_friction(plant=plant, scene_graph=scene_graph, body=body, mu=mu)
    plant.Finalize()

    if box is not None:
        plant.SetDefaultFloatingBaseBodyPose(
            plant.GetBodyByName("box", box),
            X_WBox(xy_yaw=scenario.box.start, height=scenario.box.size[2]),
        )
    for arm in arms:
        plant.SetDefaultPositions(arm.iiwa, np.asarray(arm.config.q0, float))

    images, head_mount = AddStereoHead(
        builder=builder,
        scene_graph=scene_graph,
        config=scenario.stereo_head,
        cameras_enabled=scenario.cameras_enabled,
    )
    occluder = scenario.occluder
    if occluder.stop > occluder.start:
        panel = builder.AddSystem(
            Occluder(scene_graph=scene_graph, config=occluder)
        )
        panel.set_name("occluder")
        builder.Connect(
            head_mount.GetOutputPort("X_WH"), panel.get_input_port()
        )
        builder.Connect(
            panel.get_output_port(),
            scene_graph.get_source_pose_port(panel.source_id),
        )
    return Scene(
        plant=plant,
        scene_graph=scene_graph,
        arms=arms,
        box=box,
        images=images,
        head_mount=head_mount,
    )


def MakeArmControlPlant(*, arm_config: ArmConfig) -> MultibodyPlant:
    """A plant of one arm with its tool (no box, no table), for model-based
    controllers. It is the nominal model: the figures of our SDF. Its world
    frame is the arm's base frame (``iiwa_link_0``): a controller knows its
    own arm, not where the arm stands in the scene."""
    plant = MultibodyPlant(time_step=0.0)
    AddArm(plant=plant, config=arm_config, X_WB=RigidTransform())
    plant.Finalize()
    return plant


def AddHoldingControllers(*, builder: DiagramBuilder, scene: Scene) -> None:
    """Holds each arm at its initial joint positions with Drake's
    ``InverseDynamicsController`` (PID plus inverse dynamics of the arm's
    nominal model). A placeholder for the visual servo controllers."""
    kp = np.full(NUM_ARM_JOINTS, 400.0)
    kd = 2 * np.sqrt(kp)
    ki = np.full(NUM_ARM_JOINTS, 10.0)
    for arm in scene.arms:
        control_plant = MakeArmControlPlant(arm_config=arm.config)
        controller = builder.AddSystem(
            InverseDynamicsController(
                control_plant, kp, ki, kd, has_reference_acceleration=False
            )
        )
        controller.set_name(f"{arm.config.name}_holding_controller")
        x0 = np.concatenate([arm.config.q0, np.zeros(NUM_ARM_JOINTS)])
        desired = builder.AddSystem(ConstantVectorSource(x0))
        desired.set_name(f"{arm.config.name}_desired_state")
        builder.Connect(
            scene.plant.get_state_output_port(arm.iiwa),
            controller.get_input_port_estimated_state(),
        )
        builder.Connect(
            desired.get_output_port(), controller.get_input_port_desired_state()
        )
        builder.Connect(
            controller.get_output_port_control(),
            scene.plant.get_actuation_input_port(arm.iiwa),
        )


def AddMeshcat(
    *, builder: DiagramBuilder, scene: Scene, scenario: Scenario, meshcat
) -> MeshcatVisualizer:
    """Adds a ``MeshcatVisualizer`` (illustration role) to ``builder``."""
    params = MeshcatVisualizerParams(
        publish_period=scenario.recording.publish_period,
        role=Role.kIllustration,
    )
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, scene.scene_graph, meshcat, params
    )
    if scenario.recording.show_proximity:
        proximity = MeshcatVisualizerParams(
            publish_period=scenario.recording.publish_period,
            role=Role.kProximity,
            prefix="proximity",
        )
        MeshcatVisualizer.AddToBuilder(
            builder, scene.scene_graph, meshcat, proximity
        )
    return visualizer


@dc.dataclass
class SceneDiagram:
    """The backbone diagram and its handles."""

    diagram: Diagram
    scene: Scene
    visualizer: MeshcatVisualizer | None
    meshcat: Meshcat | None


def BuildSceneDiagram(
    *, scenario: Scenario, meshcat: Meshcat | None = None
) -> SceneDiagram:
    """The backbone diagram: scene, holding controllers, Meshcat (if given).

    The stereo images are exported as ``left_image`` and ``right_image``.
    """
    builder = DiagramBuilder()
    scene = AddScene(builder=builder, scenario=scenario)
    AddHoldingControllers(builder=builder, scene=scene)
    for name, port in scene.images.items():
        builder.ExportOutput(port, f"{name}_image")
    visualizer = None
    if meshcat is not None:
        visualizer = AddMeshcat(
            builder=builder, scene=scene, scenario=scenario, meshcat=meshcat
        )
    diagram = builder.Build()
    diagram.set_name("push_servo_scene")
    return SceneDiagram(
        diagram=diagram, scene=scene, visualizer=visualizer, meshcat=meshcat
    )
