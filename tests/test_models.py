"""Tests of the SDF models under ``models/`` (package ``push_servo``)."""

import numpy as np
import pytest
from pydrake.geometry import Box, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import RevoluteJoint
from pydrake.systems.framework import DiagramBuilder

from push_servo.scene.parsing import MakeParser, models_dir

MODELS = models_dir()
SDF_FILES = sorted(MODELS.rglob("*.sdf"))
IIWA_URL = "package://push_servo/iiwa14/iiwa14.sdf"
BOX_URL = "package://push_servo/box/box.sdf"
TABLE_URL = "package://push_servo/table/table.sdf"

# Published iiwa14 figures, one row per joint 1..7:
# (position limit, velocity limit, effort limit, gear ratio, rotor inertia).
IIWA_DRIVES = [
    (2.96706, 1.48353, 320.0, 160.0, 1.321e-4),
    (2.09440, 1.48353, 320.0, 160.0, 1.321e-4),
    (2.96706, 1.74533, 176.0, 160.0, 1.321e-4),
    (2.09440, 1.30900, 176.0, 160.0, 1.321e-4),
    (2.96706, 2.26893, 110.0, 100.0, 1.321e-4),
    (2.09440, 2.35619, 40.0, 160.0, 4.54e-5),
    (3.05433, 2.35619, 40.0, 160.0, 4.54e-5),
]
# Masses of links 1..7 [kg].
IIWA_LINK_MASSES = [5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2]
# Sum of the z offsets from link 0 to the flange at q = 0 [m].
FLANGE_HEIGHT = (
    0.1575 + 0.2025 + 0.2045 + 0.2155 + 0.1845 + 0.2155 + 0.081 + 0.045
)


def _make_plant():
    """Returns (builder, plant, scene_graph) with a 1 ms discrete plant."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.001), builder
    )
    return builder, plant, scene_graph


def _add_welded_iiwa(plant):
    """Adds the iiwa with link 0 welded at the world origin."""
    (iiwa,) = MakeParser(plant=plant).AddModels(url=IIWA_URL)
    plant.WeldFrames(
        plant.world_frame(), plant.GetFrameByName("iiwa_link_0", iiwa)
    )
    return iiwa


def test_sdf_files_found():
    names = {path.relative_to(MODELS).as_posix() for path in SDF_FILES}
    assert names == {
        "iiwa14/iiwa14.sdf",
        "tools/pusher_tool_left.sdf",
        "tools/pusher_tool_right.sdf",
        "table/table.sdf",
        "box/box.sdf",
        "fiducials/fiducials.sdf",
    }


@pytest.mark.parametrize("path", SDF_FILES, ids=lambda p: p.name)
def test_sdf_parses_and_finalizes(path):
    _, dut, _ = _make_plant()
    models = MakeParser(plant=dut).AddModels(str(path))
    assert len(models) == 1
    dut.Finalize()
    assert dut.is_finalized()
    assert dut.num_bodies() > 1


# Drake's downloadable model package, spelled in two parts so that this
# file does not itself match a search for references to it.
REMOTE_PACKAGE = "drake" + "_models"


def test_no_remote_model_package_reference():
    offenders = [
        path.relative_to(MODELS).as_posix()
        for path in MODELS.rglob("*")
        if path.is_file() and REMOTE_PACKAGE in path.read_text()
    ]
    assert offenders == []


def test_iiwa_joints_limits_and_drives():
    _, dut, _ = _make_plant()
    iiwa = _add_welded_iiwa(dut)
    dut.Finalize()
    assert dut.num_positions(iiwa) == 7
    assert dut.num_actuated_dofs(iiwa) == 7
    actuators = {
        dut.get_joint_actuator(index).joint().name(): dut.get_joint_actuator(
            index
        )
        for index in dut.GetJointActuatorIndices(iiwa)
    }
    assert sorted(actuators) == [f"iiwa_joint_{i}" for i in range(1, 8)]
    for i, (q_max, v_max, effort, gear, rotor) in enumerate(IIWA_DRIVES, 1):
        name = f"iiwa_joint_{i}"
        joint = dut.GetJointByName(name, iiwa)
        assert isinstance(joint, RevoluteJoint), name
        np.testing.assert_allclose(
            joint.revolute_axis(), [0, 0, 1], rtol=0, atol=1e-12
        )
        # Link i has the frame of joint i.
        X_CJc = joint.frame_on_child().GetFixedPoseInBodyFrame()
        assert X_CJc.IsNearlyIdentity(1e-12), name
        np.testing.assert_allclose(joint.position_lower_limits(), [-q_max])
        np.testing.assert_allclose(joint.position_upper_limits(), [q_max])
        np.testing.assert_allclose(joint.velocity_lower_limits(), [-v_max])
        np.testing.assert_allclose(joint.velocity_upper_limits(), [v_max])
        actuator = actuators[name]
        assert actuator.effort_limit() == pytest.approx(effort), name
        assert actuator.default_gear_ratio() == pytest.approx(gear), name
        assert actuator.default_rotor_inertia() == pytest.approx(rotor), name
        assert joint.default_damping() == pytest.approx(0.5), name


def test_iiwa_flange_at_zero_configuration():
    _, dut, _ = _make_plant()
    _add_welded_iiwa(dut)
    dut.Finalize()
    context = dut.CreateDefaultContext()
    dut.SetPositions(context, np.zeros(7))
    X_WF = dut.GetFrameByName("iiwa_flange").CalcPoseInWorld(context)
    np.testing.assert_allclose(
        X_WF.translation(), [0.0, 0.0, FLANGE_HEIGHT], rtol=0, atol=1e-9
    )
    assert FLANGE_HEIGHT == pytest.approx(1.306, abs=1e-12)
    np.testing.assert_allclose(
        X_WF.rotation().matrix(), np.eye(3), rtol=0, atol=1e-9
    )


def test_iiwa_link_masses():
    _, dut, _ = _make_plant()
    iiwa = _add_welded_iiwa(dut)
    dut.Finalize()
    masses = [
        dut.GetBodyByName(f"iiwa_link_{i}", iiwa).default_mass()
        for i in range(1, 8)
    ]
    np.testing.assert_allclose(masses, IIWA_LINK_MASSES)
    assert sum(masses) == pytest.approx(sum(IIWA_LINK_MASSES), abs=1e-12)


def test_iiwa_wrist_collision_filter():
    builder, dut, scene_graph = _make_plant()
    iiwa = _add_welded_iiwa(dut)
    dut.Finalize()
    inspector = scene_graph.model_inspector()

    def collision_geometry(link):
        body = dut.GetBodyByName(link, iiwa)
        (geometry,) = dut.GetCollisionGeometriesForBody(body)
        return geometry

    g5, g6, g7 = (collision_geometry(f"iiwa_link_{i}") for i in (5, 6, 7))
    assert inspector.CollisionFiltered(g5, g7)
    assert inspector.CollisionFiltered(g5, g6)
    assert inspector.CollisionFiltered(g6, g7)
    # Not filtered beyond adjacency for the rest of the arm.
    g1 = collision_geometry("iiwa_link_1")
    assert not inspector.CollisionFiltered(g1, g7)


def test_box_mass_and_inertia():
    _, dut, _ = _make_plant()
    (box,) = MakeParser(plant=dut).AddModels(url=BOX_URL)
    dut.Finalize()
    body = dut.GetBodyByName("box", box)
    m, a, b, c = 2.0, 0.40, 0.30, 0.15
    assert body.default_mass() == pytest.approx(m, abs=1e-12)
    M_BBo_B = body.default_spatial_inertia()
    np.testing.assert_allclose(M_BBo_B.get_com(), np.zeros(3), atol=1e-12)
    I_expected = (
        np.diag([m * (b**2 + c**2), m * (a**2 + c**2), m * (a**2 + b**2)])
        / 12.0
    )
    np.testing.assert_allclose(
        M_BBo_B.CalcRotationalInertia().CopyToFullMatrix3(),
        I_expected,
        rtol=0,
        atol=1e-12,
    )


def test_box_top_frames_and_corner_order():
    _, dut, _ = _make_plant()
    (box,) = MakeParser(plant=dut).AddModels(url=BOX_URL)
    dut.Finalize()
    context = dut.CreateDefaultContext()
    body_frame = dut.GetFrameByName("box", box)

    def p_BQ(name):
        frame = dut.GetFrameByName(name, box)
        return frame.CalcPose(context, body_frame).translation()

    np.testing.assert_allclose(p_BQ("top_centre"), [0, 0, 0.075])
    corners = np.array([p_BQ(f"corner_{i}") for i in range(4)])
    np.testing.assert_allclose(
        corners,
        [
            [0.2, 0.15, 0.075],
            [-0.2, 0.15, 0.075],
            [-0.2, -0.15, 0.075],
            [0.2, -0.15, 0.075],
        ],
    )
    # Counter-clockwise seen from above: positive signed (shoelace) area.
    x, y = corners[:, 0], corners[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area == pytest.approx(0.40 * 0.30)


def test_table_top_at_body_origin_and_friction():
    _, dut, scene_graph = _make_plant()
    (table,) = MakeParser(plant=dut).AddModels(url=TABLE_URL)
    (box,) = MakeParser(plant=dut).AddModels(url=BOX_URL)
    dut.Finalize()
    inspector = scene_graph.model_inspector()
    (g_table,) = dut.GetCollisionGeometriesForBody(
        dut.GetBodyByName("table_top", table)
    )
    (g_box,) = dut.GetCollisionGeometriesForBody(dut.GetBodyByName("box", box))
    shape = inspector.GetShape(g_table)
    assert isinstance(shape, Box)
    np.testing.assert_allclose(
        [shape.width(), shape.depth(), shape.height()], [1.6, 1.4, 0.05]
    )
    p_BG = inspector.GetPoseInFrame(g_table).translation()
    np.testing.assert_allclose(p_BG, [0.45, 0.0, -0.025])
    assert p_BG[2] + shape.height() / 2 == pytest.approx(0.0, abs=1e-12)

    def mu(geometry):
        props = inspector.GetProximityProperties(geometry)
        return props.GetProperty("material", "coulomb_friction")

    a, b = mu(g_table), mu(g_box)
    for get in ("static_friction", "dynamic_friction"):
        mu_a, mu_b = getattr(a, get)(), getattr(b, get)()
        assert 2 * mu_a * mu_b / (mu_a + mu_b) == pytest.approx(0.3, abs=1e-4)
    table_props = inspector.GetProximityProperties(g_table)
    box_props = inspector.GetProximityProperties(g_box)
    assert table_props.HasProperty("hydroelastic", "compliance_type")
    assert box_props.GetProperty(
        "hydroelastic", "hydroelastic_modulus"
    ) == pytest.approx(1e6)


@pytest.mark.parametrize("side", ["left", "right"])
def test_tool_fingertip_beyond_flange(side):
    builder, dut, scene_graph = _make_plant()
    _add_welded_iiwa(dut)
    (tool,) = MakeParser(plant=dut).AddModels(
        url=f"package://push_servo/tools/pusher_tool_{side}.sdf"
    )
    tool_body = dut.GetBodyByName("tool_body", tool)
    dut.WeldFrames(
        dut.GetFrameByName("iiwa_flange"),
        tool_body.body_frame(),
        RigidTransform(),
    )
    dut.Finalize()
    context = dut.CreateDefaultContext()
    dut.SetPositions(context, [0.3, -0.7, 0.2, 1.1, -0.4, 0.9, 0.5])

    X_WF = dut.GetFrameByName("iiwa_flange").CalcPoseInWorld(context)
    X_WT = dut.GetFrameByName("fingertip", tool).CalcPoseInWorld(context)
    p_FT_W = X_WT.translation() - X_WF.translation()
    p_FT_F = X_WF.rotation().inverse().multiply(p_FT_W)
    np.testing.assert_allclose(p_FT_F, [0, 0, 0.25], rtol=0, atol=1e-9)
    # Same point along the flange +z axis, expressed in the world.
    np.testing.assert_allclose(
        p_FT_W, 0.25 * X_WF.rotation().col(2), rtol=0, atol=1e-9
    )

    # The fingertip collision sphere is centred on the fingertip frame.
    inspector = scene_graph.model_inspector()
    spheres = [
        g
        for g in dut.GetCollisionGeometriesForBody(tool_body)
        if isinstance(inspector.GetShape(g), Sphere)
    ]
    assert len(spheres) == 1
    (g_tip,) = spheres
    assert inspector.GetShape(g_tip).radius() == pytest.approx(0.02)
    np.testing.assert_allclose(
        inspector.GetPoseInFrame(g_tip).translation(), [0, 0, 0.25]
    )
    props = inspector.GetProximityProperties(g_tip)
    assert props.GetProperty("hydroelastic", "hydroelastic_modulus") == (
        pytest.approx(5e6)
    )
    friction = props.GetProperty("material", "coulomb_friction")
    assert friction.static_friction() == pytest.approx(0.5)
    assert friction.dynamic_friction() == pytest.approx(0.5)

    marker = dut.GetFrameByName("marker", tool)
    assert marker.body().index() == tool_body.index()
    np.testing.assert_allclose(
        marker.GetFixedPoseInBodyFrame().translation(),
        [0, 0, 0.175],
        rtol=0,
        atol=1e-12,
    )


def test_tool_files_differ_only_in_name_and_marker_colour():
    left = (MODELS / "tools/pusher_tool_left.sdf").read_text().splitlines()
    right = (MODELS / "tools/pusher_tool_right.sdf").read_text().splitlines()
    assert len(left) == len(right)
    differing = [(a, b) for a, b in zip(left, right, strict=True) if a != b]
    assert len(differing) == 3
    joined = "\n".join(b for _, b in differing)
    assert 'name="pusher_tool_right"' in joined
    assert "<diffuse>0 0.25 1 1</diffuse>" in joined
    assert "<diffuse>0 0.8 0 1</diffuse>" in "\n".join(a for a, _ in differing)
