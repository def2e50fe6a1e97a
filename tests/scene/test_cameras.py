"""Both cameras of the default scene see the whole box top and both tool
markers: pixel masks of the rendered images against the projection of the
true geometry (true camera poses and intrinsics, test-side only)."""

import cv2
import numpy as np
import pytest

from push_servo.images import rgb_array
from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import Scenario
from push_servo.scene.stereo_head import (
    camera_configs,
    intrinsic_matrix,
    stereo_camera_poses,
)

SLAB_HEIGHT = 0.002  # The yellow slab's top is this far above the box top.
MARKER_RADIUS = 0.025


def project(*, K, X_WC, p_W):
    p_C = np.array([X_WC.inverse() @ p for p in np.atleast_2d(p_W)])
    assert np.all(p_C[:, 2] > 0), "point behind the camera"
    uv = (K @ p_C.T).T
    return uv[:, :2] / uv[:, 2:]


def yellow_or_magenta(rgb):
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    yellow = (r > 180) & (g > 140) & (b < 90)
    magenta = (r > 180) & (g < 90) & (b > 180)
    return yellow | magenta


# Hue ranges (OpenCV's 0-180 scale) of the saturated marker colours.
MARKER_HUES = {"iiwa_left": (50, 70), "iiwa_right": (105, 125)}


def marker_mask(rgb, hues):
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    return (h >= hues[0]) & (h <= hues[1]) & (s > 150) & (v > 60)


@pytest.fixture(scope="module")
def rendered():
    scenario = Scenario()
    built = BuildSceneDiagram(scenario=scenario)
    diagram = built.diagram
    context = diagram.CreateDefaultContext()
    images = {}
    for name in ("left", "right"):
        camera = diagram.GetSubsystemByName(f"{name}_camera")
        sub = camera.GetMyContextFromRoot(context)
        images[name] = rgb_array(camera.color_image_output_port().Eval(sub))
    plant = built.scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    box = plant.GetBodyByName("box")
    X_WB = plant.EvalBodyPoseInWorld(plant_context, box)
    hx, hy, hz = np.array(scenario.box.size) / 2
    top = np.array(
        [
            X_WB @ np.array([sx * hx, sy * hy, hz + SLAB_HEIGHT])
            for sx, sy in [(1, 1), (-1, 1), (-1, -1), (1, -1)]
        ]
    )
    markers = {
        arm.config.name: plant.CalcPointsPositions(
            plant_context,
            plant.GetFrameByName("marker", arm.tool),
            [0, 0, 0],
            plant.world_frame(),
        ).ravel()
        for arm in built.scene.arms
    }
    cameras = dict(
        zip(
            ("left", "right"),
            zip(
                camera_configs(config=scenario.stereo_head),
                stereo_camera_poses(config=scenario.stereo_head),
                strict=True,
            ),
            strict=True,
        )
    )
    return images, top, markers, cameras


@pytest.mark.parametrize("name", ["left", "right"])
def test_box_top_mask_matches_projection(rendered, name):
    images, top, _, cameras = rendered
    camera, X_WC = cameras[name]
    K = intrinsic_matrix(camera=camera)
    rgb = images[name]
    h, w = rgb.shape[:2]
    uv = project(K=K, X_WC=X_WC, p_W=top)
    margin = 10
    assert np.all(uv >= margin) and np.all(uv[:, 0] < w - margin)
    assert np.all(uv[:, 1] < h - margin), "box top leaves the image"
    expected = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(expected, np.round(uv * 16).astype(np.int32), 1, 8, 4)
    seen = yellow_or_magenta(rgb)
    inter = np.logical_and(seen, expected).sum()
    union = np.logical_or(seen, expected).sum()
    assert expected.sum() > 5000, "box top too small in the image"
    assert inter / union > 0.97, f"IoU {inter / union:.3f}"


@pytest.mark.parametrize("name", ["left", "right"])
def test_tool_markers_are_seen_where_projected(rendered, name):
    images, _, markers, cameras = rendered
    camera, X_WC = cameras[name]
    K = intrinsic_matrix(camera=camera)
    for arm, p_WM in markers.items():
        (uv,) = project(K=K, X_WC=X_WC, p_W=p_WM)
        mask = marker_mask(images[name], MARKER_HUES[arm]).astype(np.uint8)
        contours, _ = cv2.findContours(
            mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
        )
        assert contours, f"{arm} marker not seen by the {name} camera"
        blob = max(contours, key=cv2.contourArea)
        # The projected radius of the marker sphere, in pixels.
        depth = (X_WC.inverse() @ p_WM)[2]
        radius = K[0, 0] * MARKER_RADIUS / depth
        area = cv2.contourArea(blob)
        assert 0.5 < area / (np.pi * radius**2) < 1.3, "marker size is off"
        # The rod hides a part of the sphere, so the centroid of what is seen
        # sits within a fraction of the radius from the true centre.
        m = cv2.moments(blob)
        centre = np.array([m["m10"], m["m01"]]) / m["m00"]
        error = np.linalg.norm(centre - uv)
        assert error < 0.3 * radius, f"{arm} marker {error:.2f} px off"
