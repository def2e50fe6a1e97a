"""Rendering and ground truth for the perception tests.

The ground truth (true camera poses, true intrinsics, true box pose) is
used here, test-side only, to project the true corners and markers. The
feature systems under test never see any of it.
"""

import dataclasses as dc
from functools import cache

import numpy as np
from pydrake.math import RigidTransform

from push_servo.images import rgb_array
from push_servo.scene.builder import BuildSceneDiagram, X_WBox
from push_servo.scene.scenario import Scenario
from push_servo.scene.stereo_head import (
    camera_configs,
    intrinsic_matrix,
    stereo_camera_poses,
)

# The visible top face is the yellow slab's top: body z = 0.075 + 0.002.
BOX_SIZE = (0.40, 0.30, 0.15)
SLAB_TOP_Z_B = 0.077
# Corner k of the top face in the box frame (box.sdf): 0 = (+x, +y), then
# counter-clockwise seen from above.
CORNER_SIGNS = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
p_BCorners = np.column_stack(
    [
        CORNER_SIGNS[:, 0] * BOX_SIZE[0] / 2,
        CORNER_SIGNS[:, 1] * BOX_SIZE[1] / 2,
        np.full(4, SLAB_TOP_Z_B),
    ]
)
p_BTopCentre = np.array([0.0, 0.0, SLAB_TOP_Z_B])

# A second head pose (to the side, higher), beside the default one.
HEAD_POSITIONS = {
    "default": None,
    "side": [1.1, 0.4, 1.4],
}


# Drake's CameraInfo puts the centre of pixel (0, 0) at (u, v) = (0, 0), as
# OpenCV does, and so do the detectors (checked on synthetic images drawn in
# that convention, see test_perception_box.py). The VTK renderer draws the
# scene half a pixel up and to the left of that model: features detected in
# rendered images sit at K-projection + RENDER_OFFSET_PX (measured by
# test_render_half_pixel_offset). The truth projected for rendered images
# includes this offset.
RENDER_OFFSET_PX = np.array([-0.5, -0.5])


def project(*, K, X_WC, p_W, render_offset=True):
    """Pixels (N, 2) of world points (N, 3) in a pinhole camera, where the
    renderer draws them (``render_offset``) or in Drake's model."""
    p_C = (X_WC.inverse().GetAsMatrix34() @ np.c_[p_W, np.ones(len(p_W))].T).T
    assert np.all(p_C[:, 2] > 0), "point behind the camera"
    uv = (K @ p_C.T).T
    uv = uv[:, :2] / uv[:, 2:]
    return uv + RENDER_OFFSET_PX if render_offset else uv


@dc.dataclass
class Rig:
    """A built scene diagram with one context and handles to render."""

    scenario: Scenario
    diagram: object
    context: object
    plant: object
    plant_context: object
    box_body: object
    cameras: dict  # name -> (system, context, K, X_WC)
    arms: list

    def set_box(self, *, xy_yaw):
        X_WB = X_WBox(xy_yaw=xy_yaw, height=BOX_SIZE[2])
        self.plant.SetFreeBodyPose(self.plant_context, self.box_body, X_WB)
        return X_WB

    def set_arm_positions(self, *, name, q):
        arm = next(a for a in self.arms if a.config.name == name)
        self.plant.SetPositions(self.plant_context, arm.iiwa, q)

    def render(self, *, camera="left"):
        """A fresh image of the current context (bypasses the hold)."""
        system, context, _, _ = self.cameras[camera]
        return system.color_image_output_port().Eval(context)

    def render_rgb(self, *, camera="left"):
        return rgb_array(self.render(camera=camera))

    def true_corners(self, *, X_WB, camera="left"):
        _, _, K, X_WC = self.cameras[camera]
        p_W = (X_WB.GetAsMatrix34() @ np.c_[p_BCorners, np.ones(4)].T).T
        return project(K=K, X_WC=X_WC, p_W=p_W)

    def true_centre(self, *, X_WB, camera="left", render_offset=True):
        _, _, K, X_WC = self.cameras[camera]
        p_W = (X_WB @ p_BTopCentre)[None]
        return project(K=K, X_WC=X_WC, p_W=p_W, render_offset=render_offset)[0]

    def true_marker(self, *, name, camera="left"):
        _, _, K, X_WC = self.cameras[camera]
        frame = self.plant.GetFrameByName(
            "marker", self.plant.GetModelInstanceByName(f"{name}_tool")
        )
        X_WM = frame.CalcPoseInWorld(self.plant_context)
        return project(K=K, X_WC=X_WC, p_W=X_WM.translation()[None])[0]


def make_scenario(*, head="default", width=640, height=480) -> Scenario:
    scenario = Scenario()
    if HEAD_POSITIONS[head] is not None:
        scenario.stereo_head.position = list(HEAD_POSITIONS[head])
    scenario.stereo_head.camera.width = width
    scenario.stereo_head.camera.height = height
    # A synchronous camera (RgbdSensor + hold): its colour port renders the
    # current context on demand, which is what these tests need.
    scenario.stereo_head.camera.output_delay = 0.0
    scenario.recording.enabled = False
    return scenario


@cache
def make_rig(*, head="default", width=640, height=480) -> Rig:
    """One scene diagram per (head, size), built once per test session."""
    scenario = make_scenario(head=head, width=width, height=height)
    built = BuildSceneDiagram(scenario=scenario)
    diagram = built.diagram
    context = diagram.CreateDefaultContext()
    plant = built.scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    cameras = {}
    configs = camera_configs(config=scenario.stereo_head)
    poses = stereo_camera_poses(config=scenario.stereo_head)
    for config, X_WC in zip(configs, poses, strict=True):
        system = diagram.GetSubsystemByName(f"{config.name}_camera")
        cameras[config.name] = (
            system,
            system.GetMyContextFromRoot(context),
            intrinsic_matrix(camera=config),
            RigidTransform(X_WC),
        )
    return Rig(
        scenario=scenario,
        diagram=diagram,
        context=context,
        plant=plant,
        plant_context=plant_context,
        box_body=plant.GetBodyByName("box", built.scene.box),
        cameras=cameras,
        arms=built.scene.arms,
    )


def box_poses(*, n, seed):
    """n box poses (x, y, yaw_deg) across the work area, yaws over +-180."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.4, 0.7, n)
    y = rng.uniform(-0.15, 0.15, n)
    yaw = np.linspace(-180, 180, n, endpoint=False) + rng.uniform(-10, 10, n)
    return [list(map(float, row)) for row in zip(x, y, yaw, strict=True)]


def corner_errors(*, detected, truth):
    """Per-corner pixel distances (4,)."""
    return np.linalg.norm(np.asarray(detected) - np.asarray(truth), axis=1)
