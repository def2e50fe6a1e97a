"""The box template renders the shipped model and scales correctly."""

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from push_servo.scene.box_model import box_sdf
from push_servo.scene.parsing import MakeParser, models_dir


def test_shipped_box_is_the_rendered_template():
    shipped = (models_dir() / "box" / "box.sdf").read_text()
    assert shipped == box_sdf(size=[0.4, 0.3, 0.15], mass=2.0)


@pytest.mark.parametrize("size,mass", [([0.5, 0.25, 0.2], 3.5)])
def test_other_size_has_the_solid_box_inertia(size, mass):
    dut = MultibodyPlant(0.0)
    MakeParser(plant=dut).AddModelsFromString(
        box_sdf(size=size, mass=mass), "sdf"
    )
    dut.Finalize()
    context = dut.CreateDefaultContext()
    body = dut.GetBodyByName("box")
    M = body.CalcSpatialInertiaInBodyFrame(context)
    assert M.get_mass() == pytest.approx(mass)
    a, b, c = size
    expected = (
        mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    )
    np.testing.assert_allclose(
        M.CalcRotationalInertia().CopyToFullMatrix3(), expected, atol=1e-12
    )
    corner = dut.GetFrameByName("corner_0").CalcPoseInBodyFrame(context)
    np.testing.assert_allclose(
        corner.translation(), [a / 2, b / 2, c / 2], atol=1e-9
    )


def test_bad_size_is_refused():
    with pytest.raises(ValueError, match="box size"):
        box_sdf(size=[0.4, 0.0, 0.15], mass=2.0)


def test_patch_square_matches_the_detector_default():
    from push_servo.perception.box_detection import BoxDetectionParams
    from push_servo.scene.box_model import patch_square_in_face

    np.testing.assert_allclose(
        patch_square_in_face(size=(0.40, 0.30)),
        BoxDetectionParams().patch_square_in_face,
        atol=1e-4,
    )


def test_a_smaller_box_is_detected_with_its_own_patch_square():
    from pydrake.systems.analysis import Simulator

    from push_servo.park.target import box_detection_params
    from push_servo.perception.box_detection import detect_box_top
    from push_servo.scene.builder import BuildSceneDiagram
    from push_servo.scene.scenario import load_scenario

    size = [0.32, 0.24, 0.12]
    scenario = load_scenario(overrides=[f"box.size={size}"])
    built = BuildSceneDiagram(scenario=scenario)
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(0.0)
    image = built.diagram.GetOutputPort("left_image").Eval(
        simulator.get_context()
    )
    rgb = np.asarray(image.data)[:, :, :3]
    assert not detect_box_top(rgb=rgb).valid  # The 0.40 x 0.30 default.
    detection = detect_box_top(
        rgb=rgb, params=box_detection_params(box_size=size[:2])
    )
    assert detection.valid, detection.reason
