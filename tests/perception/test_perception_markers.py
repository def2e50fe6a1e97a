"""detect_markers on images rendered by the scene: the detected marker
centres against the projection of the true marker frames (true cameras,
true arm states; test-side only). The arms are posed with the fingertip IK
so that the tools are in view: free in the air, beside the box and
touching its far side (the pushing posture: the marker at the box top's
height, cut by the rod above and the box top below)."""

from functools import cache

import numpy as np
import pytest
from perception_test_helpers import make_rig

from push_servo.perception.tool_detection import (
    DEFAULT_MARKER_COLOURS,
    MarkerColour,
    detect_markers,
    fit_circle,
)
from push_servo.scene.arm_ik import solve_fingertip_ik
from push_servo.scene.builder import MakeArmControlPlant, X_WBase

BOX_POSE = [0.55, 0.0, 0.0]  # Far face at x = 0.35.
# Fingertip targets (x, y, z) per arm, mirrored in y for the right arm.
TARGETS = {
    "free_low": [0.5, 0.3, 0.075],
    "free_high": [0.55, 0.25, 0.3],
    "beside_box": [0.55, 0.17, 0.075],
    "touching_far_side": [0.33, 0.08, 0.075],
    "wide": [0.45, 0.45, 0.1],
}
HEADS = ("default", "side")


@cache
def arm_postures():
    """Joint positions per (posture, arm), from the fingertip IK."""
    rig = make_rig(head="default")
    out = {}
    for arm in rig.arms:
        plant = MakeArmControlPlant(arm_config=arm.config)
        X_WB = X_WBase(xy_yaw=arm.config.base_xy_yaw)
        sign = 1.0 if arm.config.base_xy_yaw[1] > 0 else -1.0
        for posture, (x, y, z) in TARGETS.items():
            result = solve_fingertip_ik(
                plant=plant, p_WF=[x, sign * y, z], X_WBase=X_WB
            )
            assert result.success, (posture, arm.config.name)
            out[posture, arm.config.name] = result.q
    return out


@pytest.fixture(scope="module")
def rendered_markers():
    """(head, posture, camera, rgb, {name: true centre})."""
    postures = arm_postures()
    rows = []
    for head in HEADS:
        rig = make_rig(head=head)
        rig.set_box(xy_yaw=BOX_POSE)
        for posture in TARGETS:
            for arm in rig.arms:
                name = arm.config.name
                rig.set_arm_positions(name=name, q=postures[posture, name])
            for camera in ("left", "right"):
                truth = {
                    arm.config.name: rig.true_marker(
                        name=arm.config.name, camera=camera
                    )
                    for arm in rig.arms
                }
                rgb = rig.render_rgb(camera=camera)
                rows.append((head, posture, camera, rgb, truth))
    return rows


def test_marker_centres_accurate(rendered_markers):
    errors = []
    for head, posture, camera, rgb, truth in rendered_markers:
        detections = detect_markers(rgb=rgb)
        assert set(detections) == set(truth)
        for name, detection in detections.items():
            where = f"{head} {posture} {camera} {name}"
            assert detection.valid, f"{where}: {detection.reason}"
            error = np.linalg.norm(detection.centre - truth[name])
            assert error < 1.0, f"{where}: {error:.2f} px"
            errors.append(error)
    assert np.median(errors) < 0.3, np.median(errors)


def test_partly_hidden_marker(rendered_markers):
    # Grey over one side of the disc (40 % of its radius in from the
    # edge): the outline that is left still gives the centre; grey over
    # all but a sliver: invalid.
    _, _, _, rgb, truth = rendered_markers[0]
    name = "iiwa_left"
    detection = detect_markers(rgb=rgb)[name]
    v, u = np.mgrid[: rgb.shape[0], : rgb.shape[1]]
    centre, radius = detection.centre, detection.radius
    for side in ([1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]):
        along = (u - centre[0]) * side[0] + (v - centre[1]) * side[1]
        image = rgb.copy()
        image[along >= 0.6 * radius] = (90, 90, 95)
        hidden = detect_markers(rgb=image)[name]
        assert hidden.valid, hidden.reason
        assert np.linalg.norm(hidden.centre - truth[name]) < 1.0
    image = rgb.copy()
    image[(u - centre[0]) >= -0.6 * radius] = (90, 90, 95)
    assert not detect_markers(rgb=image)[name].valid


def test_no_marker_is_invalid():
    rgb = np.full((480, 640, 3), (122, 111, 100), np.uint8)
    for detection in detect_markers(rgb=rgb).values():
        assert not detection.valid
        assert np.all(np.isnan(detection.centre))


def test_colour_from_rgb():
    green = MarkerColour.from_rgb(rgb=(0.0, 0.8, 0.0))
    blue = MarkerColour.from_rgb(rgb=(0.0, 0.25, 1.0))
    assert green.hue[0] < 60 < green.hue[1]
    assert blue.hue[0] < 112 < blue.hue[1]
    assert DEFAULT_MARKER_COLOURS["iiwa_left"] == green
    assert DEFAULT_MARKER_COLOURS["iiwa_right"] == blue


def test_fit_circle_exact():
    angles = np.linspace(0.3, 2.0, 20)
    points = np.c_[3 + 7 * np.cos(angles), -2 + 7 * np.sin(angles)]
    centre, radius = fit_circle(points=points)
    assert np.allclose(centre, [3, -2]) and np.isclose(radius, 7)
