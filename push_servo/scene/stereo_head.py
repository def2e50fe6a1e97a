"""The stereo head: two RgbdSensors on a rigid rig, sampled at a fixed rate.

The head is a small ``Diagram`` with a left and a right ``RgbdSensor`` and a
``ZeroOrderHold`` on each colour image, so that the cameras render at the
configured rate (25 Hz by default) and the rest of the diagram sees a frame
that is held between samples. Only colour is rendered.
"""

import copy

import numpy as np
from pydrake.common.schema import Transform
from pydrake.common.value import Value
from pydrake.geometry import (
    MakeRenderEngineVtk,
    RenderEngineVtkParams,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ZeroOrderHold
from pydrake.systems.sensors import CameraConfig, ImageRgba8U, RgbdSensor

from push_servo.scene.scenario import StereoHeadConfig
from push_servo.scene.stereo_head_mount import (
    StereoHeadMount,
    head_pose_schedule,
)
from push_servo.scene.zoom_camera import ZoomCamera


def look_at_rotation(
    *, p_WC: np.ndarray, p_WT: np.ndarray, roll_deg: float = 0.0
) -> RotationMatrix:
    """Returns R_WC for a camera at p_WC whose optical axis (+z) points at
    p_WT, image +x to the right and +y down (Drake's camera frame), with the
    world +z as the up hint, turned by ``roll_deg`` about the optical axis.
    """
    z = np.asarray(p_WT, float) - np.asarray(p_WC, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:  # Looking straight down.
        x = np.array([0.0, -1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R_WC = RotationMatrix(np.column_stack([x, y, z]))
    return R_WC @ RotationMatrix.MakeZRotation(np.deg2rad(roll_deg))


def stereo_camera_poses(
    *, config: StereoHeadConfig
) -> tuple[RigidTransform, RigidTransform]:
    """Returns the true initial poses (X_WL, X_WR) of the two cameras."""
    R_WL = look_at_rotation(
        p_WC=config.position, p_WT=config.look_at, roll_deg=config.roll_deg
    )
    p_WL = np.asarray(config.position, float)
    X_WL = RigidTransform(R_WL, p_WL)
    X_WR = RigidTransform(R_WL, p_WL + config.baseline * R_WL.col(0))
    return X_WL, X_WR


def camera_configs(
    *, config: StereoHeadConfig
) -> tuple[CameraConfig, CameraConfig]:
    """Returns Drake ``CameraConfig``s of the left and right cameras."""
    out = []
    for name, X_WC in zip(
        ("left", "right"), stereo_camera_poses(config=config), strict=True
    ):
        camera = copy.deepcopy(config.camera)
        camera.name = name
        camera.focal = CameraConfig.FocalLength(
            x=config.focal_px, y=config.focal_px
        )
        camera.X_PB = Transform(X_WC)
        out.append(camera)
    return tuple(out)


def intrinsic_matrix(*, camera: CameraConfig) -> np.ndarray:
    """The 3x3 pinhole matrix K of a ``CameraConfig`` (true intrinsics)."""
    color, _ = camera.MakeCameras()
    return color.core().intrinsics().intrinsic_matrix()


def render_engine_params(*, camera: CameraConfig) -> RenderEngineVtkParams:
    """The parameters of the cameras' VTK renderer: headless (EGL), the
    camera's background, Drake's defaults otherwise (one camera light, no
    shadows, no environment map, no tone mapping, no SSAO: the cheapest
    the engine offers; ``benchmarks/bench_render.py`` times the others)."""
    params = RenderEngineVtkParams(backend="EGL")
    params.default_clear_color = camera.background.rgba[:3]
    return params


def add_renderer(*, scene_graph: SceneGraph, camera: CameraConfig) -> None:
    """Adds the headless VTK renderer the cameras use, once."""
    if not scene_graph.HasRenderer(camera.renderer_name):
        scene_graph.AddRenderer(
            camera.renderer_name,
            MakeRenderEngineVtk(render_engine_params(camera=camera)),
        )


def head_camera_poses(*, baseline: float) -> dict[str, RigidTransform]:
    """The cameras' poses in the head frame H (the left camera's frame)."""
    return {
        "left": RigidTransform(),
        "right": RigidTransform([baseline, 0.0, 0.0]),
    }


def AddStereoHead(
    *,
    builder: DiagramBuilder,
    scene_graph: SceneGraph,
    config: StereoHeadConfig,
    cameras_enabled: bool = True,
) -> tuple[dict, StereoHeadMount]:
    """Adds the head mount and the left and right cameras to ``builder``.

    The cameras are ``RgbdSensor``s named ``left_camera`` and
    ``right_camera``, attached to the mount's ``stereo_head`` frame, each
    followed by a ``ZeroOrderHold`` (``left_image_hold``,
    ``right_image_hold``) at the camera rate. Returns the two held
    colour-image output ports (under ``"left"`` and ``"right"``; none when
    ``cameras_enabled`` is false) and the mount.
    """
    X_WL, _ = stereo_camera_poses(config=config)
    mount = builder.AddSystem(
        StereoHeadMount(
            scene_graph=scene_graph,
            schedule=head_pose_schedule(X_WH0=X_WL, moves=config.moves),
            baseline=config.baseline,
        )
    )
    mount.set_name("stereo_head_mount")
    builder.Connect(
        mount.GetOutputPort("geometry_pose"),
        scene_graph.get_source_pose_port(mount.source_id),
    )
    X_HC = head_camera_poses(baseline=config.baseline)
    ports = {}
    for camera in camera_configs(config=config) if cameras_enabled else []:
        add_renderer(scene_graph=scene_graph, camera=camera)
        if config.zooms:
            sensor = builder.AddSystem(
                ZoomCamera(
                    parent_id=mount.frame_id,
                    X_PB=X_HC[camera.name],
                    camera=camera,
                    zooms=config.zooms,
                )
            )
            image = sensor.GetOutputPort("color_image")
            query = sensor.GetInputPort("query_object")
        else:
            color, depth = camera.MakeCameras()
            sensor = builder.AddSystem(
                RgbdSensor(
                    parent_id=mount.frame_id,
                    X_PB=X_HC[camera.name],
                    color_camera=color,
                    depth_camera=depth,
                )
            )
            image = sensor.color_image_output_port()
            query = sensor.query_object_input_port()
        sensor.set_name(f"{camera.name}_camera")
        builder.Connect(scene_graph.get_query_output_port(), query)
        hold = builder.AddSystem(
            ZeroOrderHold(
                period_sec=1.0 / camera.fps,
                abstract_model_value=Value(
                    ImageRgba8U(camera.width, camera.height)
                ),
            )
        )
        hold.set_name(f"{camera.name}_image_hold")
        builder.Connect(image, hold.get_input_port())
        ports[camera.name] = hold.get_output_port()
    return ports, mount
