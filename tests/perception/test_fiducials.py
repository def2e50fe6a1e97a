"""Zoom: the zoom camera, the fiducials and the target transfer."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from push_servo.perception.box_detection import detect_box_top
from push_servo.perception.fiducials import (
    TargetTransfer,
    detect_fiducials,
    transfer_homography,
)
from push_servo.pushing.polar_state import apply_homography
from push_servo.scene.builder import BuildSceneDiagram
from push_servo.scene.scenario import Scenario, ZoomStep, load_scenario
from push_servo.scene.zoom_camera import zoom_scale

SCALE = 1.15


def _rgb(image):
    return np.asarray(image.data)[:, :, :3].copy()


@pytest.fixture(scope="module")
def images():
    """Left images before and after a zoom, and one without ZoomCamera."""
    scenario = load_scenario(overrides=["fiducials=true"])
    scenario.stereo_head.zooms = [
        ZoomStep(time=0.05, duration=0.01, focal_scale=SCALE)
    ]
    built = BuildSceneDiagram(scenario=scenario)
    simulator = Simulator(built.diagram)
    context = simulator.get_context()
    port = built.diagram.GetOutputPort("left_image")
    simulator.AdvanceTo(0.0)  # The image holds sample at t = 0.
    before = _rgb(port.Eval(context))
    simulator.AdvanceTo(0.2)
    after = _rgb(port.Eval(context))
    plain = load_scenario(overrides=["fiducials=true"])
    built = BuildSceneDiagram(scenario=plain)
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(0.0)
    fixed = _rgb(
        built.diagram.GetOutputPort("left_image").Eval(simulator.get_context())
    )
    return before, after, fixed


def test_zoom_schedule_ramps_and_holds():
    zooms = [ZoomStep(time=2.0, duration=1.0, focal_scale=1.2)]
    values = [zoom_scale(zooms=zooms, t=t) for t in (0.0, 2.0, 2.5, 3.0, 9.0)]
    np.testing.assert_allclose(values, [1.0, 1.0, 1.1, 1.2, 1.2])


def test_unzoomed_camera_renders_like_the_rgbd_sensor(images):
    before, _, fixed = images
    assert before.std() > 10.0  # A rendered scene, not an empty frame.
    assert np.abs(before.astype(int) - fixed).mean() < 0.5


def test_fiducials_give_the_zoom(images):
    before, after, _ = images
    target = detect_fiducials(rgb=before)
    current = detect_fiducials(rgb=after)
    assert target is not None and current is not None
    H = transfer_homography(target=target, current=current)
    # True zoom: scaling by SCALE about the principal point (319.5, 239.5).
    assert H[0, 0] == pytest.approx(SCALE, abs=2e-3)
    centre = np.array([319.5, 239.5])
    np.testing.assert_allclose(H[:2, 2], (1 - SCALE) * centre, atol=0.6)


def test_transfer_maps_the_box_corners_into_the_zoomed_image(images):
    """The box does not move: its corners in the zoomed image are the
    unzoomed ones mapped by the measured transfer (what the goal needs)."""
    before, after, _ = images
    dut = TargetTransfer(
        target_fiducials=detect_fiducials(rgb=before), period=0.04, offset=0
    )
    context = dut.CreateDefaultContext()
    from pydrake.systems.sensors import ImageRgba8U

    image = ImageRgba8U(after.shape[1], after.shape[0])
    image.mutable_data[:, :, :3] = after
    image.mutable_data[:, :, 3] = 255
    dut.get_input_port().FixValue(context, image)
    np.testing.assert_array_equal(
        dut.GetOutputPort("H_CT").Eval(context), np.eye(3).ravel()
    )
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    H = np.asarray(dut.GetOutputPort("H_CT").Eval(context)).reshape(3, 3)
    mapped = apply_homography(H=H, p=detect_box_top(rgb=before).corners)
    zoomed = detect_box_top(rgb=after).corners
    assert np.abs(mapped - zoomed).max() < 0.6


def test_no_fiducials_without_the_option():
    built = BuildSceneDiagram(scenario=Scenario())
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(0.0)
    rgb = _rgb(
        built.diagram.GetOutputPort("left_image").Eval(simulator.get_context())
    )
    assert rgb.std() > 10.0
    assert detect_fiducials(rgb=rgb) is None
