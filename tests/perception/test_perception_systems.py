"""BoxFeatures and ToolFeatures the Drake way: dut, FixValue, the periodic
update, Eval; their timing against the scene's cameras in a Simulator; and
the uncalibrated boundary of the perception package."""

import ast
from pathlib import Path

import numpy as np
import pytest
from perception_test_helpers import make_rig, make_scenario
from pydrake.common.value import Value
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource
from pydrake.systems.sensors import ImageRgba8U

import push_servo.perception.box_features as box_features_module
from push_servo.perception.box_detection import detect_box_top
from push_servo.perception.box_features import (
    BoxFeatures,
    corners_from_output,
)
from push_servo.perception.sampling import DEFAULT_PERIOD, camera_sampling
from push_servo.perception.tool_detection import detect_markers
from push_servo.perception.tool_features import ToolFeatures
from push_servo.scene.builder import AddHoldingControllers, AddScene
from push_servo.scene.stereo_head import camera_configs

ARMS = ("iiwa_left", "iiwa_right")


@pytest.fixture(scope="module")
def scene_image():
    """A rendered ImageRgba8U (box at its start pose, arms at q0) and its
    RGB array."""
    rig = make_rig(head="default")
    rig.set_box(xy_yaw=[0.55, 0.05, 30.0])
    for arm in rig.arms:
        rig.set_arm_positions(name=arm.config.name, q=arm.config.q0)
    image = rig.render()
    return image, np.asarray(image.data)[:, :, :3].copy()


def update(dut, context):
    """Runs the periodic discrete update once (as the Simulator would)."""
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))


def black_image(width=640, height=480):
    image = ImageRgba8U(width, height)
    image.mutable_data[:, :, 3] = 255
    return image


def test_box_features_ports():
    dut = BoxFeatures()
    dut.set_name("box_features")
    assert dut.get_input_port().get_name() == "image"
    names = [dut.get_output_port(i).get_name() for i in range(3)]
    assert names == ["corners", "centroid", "valid"]
    assert [dut.get_output_port(i).size() for i in range(3)] == [8, 2, 1]
    timing = dut.GetUniquePeriodicDiscreteUpdateAttribute()
    assert timing.period_sec() == pytest.approx(DEFAULT_PERIOD)
    assert timing.offset_sec() == 0.0
    timing = BoxFeatures(period=0.1, offset=0.02)
    timing = timing.GetUniquePeriodicDiscreteUpdateAttribute()
    assert (timing.period_sec(), timing.offset_sec()) == (0.1, 0.02)
    assert ".. pydrake_system::" in BoxFeatures.__doc__


def test_box_features_match_the_function(scene_image):
    image, rgb = scene_image
    dut = BoxFeatures()
    context = dut.CreateDefaultContext()
    dut.get_input_port().FixValue(context, image)
    update(dut, context)
    expected = detect_box_top(rgb=rgb)
    assert expected.valid
    corners = dut.GetOutputPort("corners").Eval(context)
    np.testing.assert_allclose(
        corners_from_output(corners=corners), expected.corners
    )
    np.testing.assert_allclose(
        dut.GetOutputPort("centroid").Eval(context), expected.centroid
    )
    assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0


def test_box_features_blank_image_holds(scene_image):
    image, _ = scene_image
    dut = BoxFeatures()
    context = dut.CreateDefaultContext()
    # Before any valid frame: valid 0, zeros.
    for blank in (black_image(), ImageRgba8U()):
        dut.get_input_port().FixValue(context, blank)
        update(dut, context)
        assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0
        assert np.all(dut.GetOutputPort("corners").Eval(context) == 0.0)
        assert np.all(dut.GetOutputPort("centroid").Eval(context) == 0.0)
    # After a valid frame, a black one: valid 0, the last detection held.
    dut.get_input_port().FixValue(context, image)
    update(dut, context)
    held = dut.GetOutputPort("corners").Eval(context).copy()
    dut.get_input_port().FixValue(context, black_image())
    update(dut, context)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0
    corners = dut.GetOutputPort("corners").Eval(context)
    assert np.all(np.isfinite(corners))
    np.testing.assert_array_equal(corners, held)
    assert np.all(np.isfinite(dut.GetOutputPort("centroid").Eval(context)))


def test_box_features_unconnected_input_is_invalid():
    dut = BoxFeatures()
    context = dut.CreateDefaultContext()
    update(dut, context)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0


def test_tool_features_ports_and_function(scene_image):
    image, rgb = scene_image
    dut = ToolFeatures()
    dut.set_name("tool_features")
    names = [
        dut.get_output_port(i).get_name() for i in range(dut.num_output_ports())
    ]
    assert names == [
        "iiwa_left_marker",
        "iiwa_left_marker_valid",
        "iiwa_right_marker",
        "iiwa_right_marker_valid",
    ]
    context = dut.CreateDefaultContext()
    dut.get_input_port().FixValue(context, image)
    update(dut, context)
    expected = detect_markers(rgb=rgb)
    for name in ARMS:
        assert expected[name].valid, expected[name].reason
        np.testing.assert_allclose(
            dut.GetOutputPort(f"{name}_marker").Eval(context),
            expected[name].centre,
        )
        assert dut.GetOutputPort(f"{name}_marker_valid").Eval(context)[0] == 1
    # A black frame: invalid, positions held.
    dut.get_input_port().FixValue(context, black_image())
    update(dut, context)
    for name in ARMS:
        assert dut.GetOutputPort(f"{name}_marker_valid").Eval(context)[0] == 0
        np.testing.assert_allclose(
            dut.GetOutputPort(f"{name}_marker").Eval(context),
            expected[name].centre,
        )


def test_tool_features_blank_image_gives_zeros():
    dut = ToolFeatures(names=["iiwa_right"])
    assert dut.num_output_ports() == 2
    context = dut.CreateDefaultContext()
    dut.get_input_port().FixValue(context, black_image())
    update(dut, context)
    assert dut.GetOutputPort("iiwa_right_marker_valid").Eval(context)[0] == 0
    np.testing.assert_array_equal(
        dut.GetOutputPort("iiwa_right_marker").Eval(context), [0.0, 0.0]
    )
    with pytest.raises(ValueError):
        ToolFeatures(names=["nobody"])


def test_detection_runs_once_per_frame(scene_image, monkeypatch):
    image, _ = scene_image
    calls = []
    real = box_features_module.detect_box_top

    def counting(**kwargs):
        calls.append(1)
        return real(**kwargs)

    monkeypatch.setattr(box_features_module, "detect_box_top", counting)
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantValueSource(Value(image)))
    dut = builder.AddSystem(BoxFeatures())
    builder.Connect(source.get_output_port(), dut.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = dut.GetMyContextFromRoot(simulator.get_context())
    simulator.AdvanceTo(0.1)  # Frames at 0, 0.04, 0.08.
    for _ in range(100):
        dut.GetOutputPort("corners").Eval(context)
    assert len(calls) == 3
    assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0


@pytest.mark.parametrize("output_delay", [0.0, 0.02])
def test_first_frame_is_seen_without_delay(output_delay):
    # The scene's camera (RgbdSensor + hold, or RgbdSensorAsync) and
    # BoxFeatures with camera_sampling: the update at the time the first
    # image appears already sees it.
    scenario = make_scenario()
    scenario.stereo_head.camera.output_delay = output_delay
    builder = DiagramBuilder()
    scene = AddScene(builder=builder, scenario=scenario)
    AddHoldingControllers(builder=builder, scene=scene)
    period, offset = camera_sampling(
        camera=camera_configs(config=scenario.stereo_head)[0]
    )
    assert offset == pytest.approx(output_delay)
    dut = builder.AddSystem(BoxFeatures(period=period, offset=offset))
    dut.set_name("box_features")
    builder.Connect(scene.images["left"], dut.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    context = dut.GetMyContextFromRoot(root)
    if output_delay > 0:
        simulator.AdvanceTo(offset - 0.0005)
        assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0
    simulator.AdvanceTo(offset + 0.0005)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0
    held = scene.images["left"].Eval(
        scene.images["left"].get_system().GetMyContextFromRoot(root)
    )
    expected = detect_box_top(rgb=np.asarray(held.data)[:, :, :3])
    np.testing.assert_allclose(
        dut.GetOutputPort("centroid").Eval(context), expected.centroid
    )


# The image feature modules (not sensor models such as projected_features).
FEATURE_MODULES = (
    "box_detection.py",
    "box_features.py",
    "sampling.py",
    "tool_detection.py",
    "tool_features.py",
)


def test_feature_systems_use_no_ground_truth():
    # The feature systems see images only: no scene, camera model or
    # plant.
    package = Path(box_features_module.__file__).parent
    forbidden = ("push_servo.scene", "push_servo.stereo", "pydrake.multibody")
    for path in (package / name for name in FEATURE_MODULES):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                modules = [node.module or ""]
            elif isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            else:
                continue
            for module in modules:
                assert not module.startswith(forbidden), (path.name, module)
