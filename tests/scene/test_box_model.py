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
