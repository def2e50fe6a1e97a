"""The parking diagram: the scene, the stereo head and the controller.

:func:`BuildParkDiagram` plays the bench: it makes the target (the box at
its goal, arms at home, seen by the left camera), makes the nominal models
with their configured errors, and wires :func:`BuildParkController`
between the cameras and the arms. Loggers record what the controller
outputs and, for scoring and plots only, the true plant state.

``perception.mode``: ``rendered`` renders the target image once and the
cameras' images at their rate, and the controller detects the features in
them. ``projected`` renders nothing: the cameras are left out of the scene
and a ``ProjectedFeatures`` per camera (``{side}_projected_features``,
bench side) gives the controller's feature inputs from the true geometry
and the true cameras; the target is projected the same way at t = 0. It
stands in for the camera and OpenCV only.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink
from pydrake.systems.sensors import ImageRgba8U

from push_servo.control.nominal_arm import NominalServo, make_nominal_servo
from push_servo.park.contact_monitor import ContactMonitor
from push_servo.park.controller import (
    BuildParkController,
    NominalModels,
    feature_input_names,
)
from push_servo.park.target import (
    TargetFeatures,
    TargetNotFound,
    target_from_image,
)
from push_servo.perception.projected_features import AddProjectedFeatures
from push_servo.scene.builder import AddMeshcat, AddScene, BuildSceneDiagram
from push_servo.scene.scenario import Scenario

LOG_PERIOD = 0.04


def _goal_scenario(scenario: Scenario) -> Scenario:
    """The scene of the target: the box at its goal, arms at home, no
    occluder."""
    return box_at(scenario=scenario, pose=scenario.box.goal)


def render_target_image(*, scenario: Scenario) -> ImageRgba8U:
    """The left camera's image of the box at its goal, arms at home."""
    built = BuildSceneDiagram(scenario=_goal_scenario(scenario))
    context = built.diagram.CreateDefaultContext()
    camera = built.diagram.GetSubsystemByName("left_camera")
    image = camera.GetOutputPort("color_image").Eval(
        camera.GetMyContextFromRoot(context)
    )
    copy = ImageRgba8U(image.width(), image.height())
    copy.mutable_data[:] = image.data
    return copy


def box_at(*, scenario: Scenario, pose) -> Scenario:
    """The scene with the box standing at ``pose`` (x, y, yaw_deg), the
    arms at home and no occluder."""
    return dc.replace(
        scenario,
        box=dc.replace(scenario.box, start=list(pose)),
        occluder=dc.replace(scenario.occluder, start=0, stop=0),
    )


def projected_at_start(*, scenario: Scenario, sides=("left",)) -> dict:
    """The projected features of each camera side at t = 0 (no rendering,
    no noise, the projected features' validity rules): side ->
    ``ProjectedFrame``."""
    scene_scenario = dc.replace(scenario, cameras_enabled=False)
    builder = DiagramBuilder()
    scene = AddScene(builder=builder, scenario=scene_scenario)
    systems = {
        side: AddProjectedFeatures(
            builder=builder,
            scene=scene,
            scenario=scene_scenario,
            side=side,
            period=1.0,
            offset=0.0,
            pixel_noise_px=0.0,
        )
        for side in sides
    }
    root = builder.Build().CreateDefaultContext()
    frames = {}
    for side, system in systems.items():
        context = system.GetMyContextFromRoot(root)
        frames[side] = system.project(
            query=system.GetInputPort("query_object").Eval(context),
            X_WH=system.GetInputPort("X_WH").Eval(context),
            t=0.0,
        )
    return frames


def project_target(*, scenario: Scenario) -> TargetFeatures:
    """The target without rendering: the box top at its goal (arms at home)
    and the fiducials projected through the true left camera at t = 0,
    with the projected features' validity rules and no noise (raises
    TargetNotFound)."""
    frame = projected_at_start(scenario=_goal_scenario(scenario))["left"]
    if frame.box_reason:
        raise TargetNotFound(
            "the goal pose does not put the box top in view of the left "
            f"camera ({frame.box_reason})"
        )
    fiducials = None
    if scenario.fiducials:
        if frame.fiducials_reason:
            raise TargetNotFound(
                f"the target does not show the fiducials "
                f"({frame.fiducials_reason})"
            )
        fiducials = frame.fiducials
    return TargetFeatures(corners=frame.corners, fiducials=fiducials)


def make_nominal_models(
    *, scenario: Scenario, rng: np.random.Generator
) -> NominalModels:
    """The nominal models with the scenario's errors (see NominalModels)."""
    servo = make_nominal_servo(scenario=scenario, rng=rng)
    return NominalModels(
        **{f.name: getattr(servo, f.name) for f in dc.fields(NominalServo)},
        box_size=tuple(scenario.box.size[:2]),
        box_height=float(scenario.box.size[2]),
        image_size=(
            scenario.stereo_head.camera.width,
            scenario.stereo_head.camera.height,
        ),
    )


@dc.dataclass
class ParkDiagram:
    diagram: Diagram
    scenario: Scenario
    scene: object
    controller: Diagram
    logs: dict[str, VectorLogSink]
    visualizer: MeshcatVisualizer | None
    target: TargetFeatures
    # The rendered target image (None with perception.mode: projected).
    target_image: ImageRgba8U | None
    contact_monitor: ContactMonitor


def BuildParkDiagram(
    *, scenario: Scenario, meshcat: Meshcat | None = None
) -> ParkDiagram:
    """The parking diagram for a two-arm scenario with the box."""
    if len(scenario.arms) != 2 or not scenario.box.enabled:
        raise ValueError("the park scenario needs two arms and the box")
    rng = np.random.default_rng(scenario.seed)
    nominal = make_nominal_models(scenario=scenario, rng=rng)
    projected = scenario.perception.mode == "projected"
    target_image = None
    if projected:
        target = project_target(scenario=scenario)
    else:
        # Detected as the controller would: with its nominal box size.
        target_image = render_target_image(scenario=scenario)
        target = target_from_image(
            target_image=target_image, box_size=nominal.box_size
        )
    builder = DiagramBuilder()
    scene = AddScene(
        builder=builder,
        scenario=dc.replace(scenario, cameras_enabled=not projected),
    )
    controller = builder.AddSystem(
        BuildParkController(
            target=target,
            nominal=nominal,
            config=scenario.park,
            inputs="features" if projected else "images",
        )
    )
    if projected:
        _connect_projected_features(
            builder=builder,
            scene=scene,
            scenario=scenario,
            nominal=nominal,
            controller=controller,
            fiducials=target.fiducials is not None,
        )
    else:
        for side in ("left", "right"):
            builder.Connect(
                scene.images[side], controller.GetInputPort(f"{side}_image")
            )
    plant = scene.plant
    for arm in scene.arms:
        name = arm.config.name
        builder.Connect(
            plant.get_state_output_port(arm.iiwa),
            controller.GetInputPort(f"{name}_state"),
        )
        builder.Connect(
            controller.GetOutputPort(f"{name}_torque"),
            plant.get_actuation_input_port(arm.iiwa),
        )
    logs = {
        "plant_state": LogVectorOutput(
            plant.get_state_output_port(), builder, LOG_PERIOD
        )
    }
    for i in range(controller.num_output_ports()):
        port = controller.get_output_port(i)
        logs[port.get_name()] = LogVectorOutput(port, builder, LOG_PERIOD)
    for name, log in logs.items():
        log.set_name(f"log_{name}")
    monitor = builder.AddSystem(ContactMonitor(scene=scene))
    builder.Connect(
        plant.get_contact_results_output_port(),
        monitor.get_input_port(),
    )
    visualizer = None
    if meshcat is not None:
        visualizer = AddMeshcat(
            builder=builder, scene=scene, scenario=scenario, meshcat=meshcat
        )
    diagram = builder.Build()
    diagram.set_name("push_servo_park")
    return ParkDiagram(
        diagram=diagram,
        scenario=scenario,
        scene=scene,
        controller=controller,
        logs=logs,
        visualizer=visualizer,
        target=target,
        target_image=target_image,
        contact_monitor=monitor,
    )


def _connect_projected_features(
    *, builder, scene, scenario, nominal, controller, fiducials: bool
) -> None:
    """A ProjectedFeatures per camera, sampled like the controller's
    feature systems would be, wired to the controller's feature inputs."""
    sources = {
        side: AddProjectedFeatures(
            builder=builder,
            scene=scene,
            scenario=scenario,
            side=side,
            period=nominal.camera_period,
            offset=nominal.camera_offset,
        )
        for side in ("left", "right")
    }
    arms = [arm.config.name for arm in scene.arms]
    for name, _ in feature_input_names(arms=arms, fiducials=fiducials):
        side, feature = name.split("_", 1)
        # The box's ports are BoxFeatures' names, the markers ToolFeatures'.
        port = {"box_corners": "corners", "box_valid": "valid"}.get(
            feature, feature
        )
        builder.Connect(
            sources[side].GetOutputPort(port), controller.GetInputPort(name)
        )


def box_pose(*, plant, plant_context) -> list[float]:
    """Ground truth, for scoring: the box's (x, y, yaw deg) on the table."""
    X_WB = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("box"))
    R = X_WB.rotation().matrix()
    yaw = math.degrees(math.atan2(R[1, 0], R[0, 0]))
    return [*map(float, X_WB.translation()[:2]), yaw]


def box_pose_errors(*, plant, plant_context, scenario: Scenario):
    """Ground truth, for scoring: (position error m, yaw error deg, tilt
    deg) of the box against its goal."""
    X_WB = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("box"))
    x, y, yaw = scenario.box.goal
    p_err = np.linalg.norm(X_WB.translation()[:2] - [x, y])
    R = X_WB.rotation().matrix()
    yaw_now = np.arctan2(R[1, 0], R[0, 0])
    yaw_err = np.rad2deg(
        np.arctan2(
            np.sin(yaw_now - np.deg2rad(yaw)), np.cos(yaw_now - np.deg2rad(yaw))
        )
    )
    tilt = np.rad2deg(np.arccos(np.clip(R[2, 2], -1, 1)))
    return float(p_err), float(yaw_err), float(tilt)
