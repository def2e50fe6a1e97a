"""How near the two arms are (``control.arm_clearance``), and the tools'
lean while they are near (``control.tool_lean``)."""

import numpy as np
import pytest
from fingertip_ik import fingertip_ik
from pydrake.systems.framework import DiagramBuilder

from push_servo.control.arm_clearance import (
    ACTIVE,
    FAR,
    FULL,
    ArmClearance,
    CellArms,
    clearance_weight,
)
from push_servo.control.nominal_arm import tool_axis
from push_servo.control.tool_lean import ToolLean, lean_factor
from push_servo.scene.builder import AddScene, MakeArmControlPlant, X_WBase
from push_servo.scene.scenario import Scenario, load_scenario

ARMS = Scenario().arms
HOME = [np.asarray(a.q0, float) for a in ARMS]
FULL_AXES = [
    tool_axis(arm=ARMS[0], others=[ARMS[1]]),
    tool_axis(arm=ARMS[1], others=[ARMS[0]]),
]
VERTICAL = [np.array([0.0, 0.0, -1.0])] * 2
# One arm far out at the midline, the other's fingertip near its own base
# at the midline: the markers 0.43 m apart (no lean by their distance).
FINGERTIPS_W = [np.array([0.58, 0.0, 0.05]), np.array([0.15, 0.0, 0.05])]


@pytest.fixture(scope="module")
def cell():
    return CellArms(arms=ARMS)


def _postures(axes):
    return [
        fingertip_ik(
            plant=MakeArmControlPlant(arm_config=arm),
            p_BF=X_WBase(xy_yaw=arm.base_xy_yaw).inverse() @ p_W,
            axis_B=axis,
        )
        for arm, p_W, axis in zip(ARMS, FINGERTIPS_W, axes, strict=True)
    ]


def _inward(turn):
    """Both shoulders turned in by ``turn`` and bent down."""
    d = np.array([turn, 0.3, 0.0, 0.3, 0.0, 0.0, 0.0])
    return [HOME[0] - d * [1, -1, 1, -1, 1, 1, 1], HOME[1] + d]


def _scene_clearance(q):
    """The least distance between the arms in the simulated scene's own
    collision geometry (table and box pairs left out)."""
    builder = DiagramBuilder()
    scene = AddScene(builder=builder, scenario=Scenario())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant = scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    for arm, q_arm in zip(scene.arms, q, strict=True):
        plant.SetPositions(plant_context, arm.iiwa, q_arm)
    inspector = scene.scene_graph.model_inspector()
    sides = [{arm.iiwa, arm.tool} for arm in scene.arms]

    def side(geometry_id):
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
        instance = body.model_instance()
        return 0 if instance in sides[0] else 1 if instance in sides[1] else 2

    query = plant.get_geometry_query_input_port().Eval(plant_context)
    return min(
        pair.distance
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(FAR)
        if {side(pair.id_A), side(pair.id_B)} == {0, 1}
    )


@pytest.mark.parametrize(
    "pose", ["home", "inward 0.3", "inward 0.45", "vertical tools"]
)
def test_the_clearance_is_the_scenes(cell, pose):
    q = {
        "home": HOME,
        "inward 0.3": _inward(0.3),
        "inward 0.45": _inward(0.45),
        "vertical tools": _postures(VERTICAL),
    }[pose]
    assert cell.clearance(q=q) == pytest.approx(_scene_clearance(q), abs=1e-9)


def test_the_clearance_system(cell):
    for q, near in ((HOME, False), (_inward(0.3), True)):
        dut = ArmClearance(arms=ARMS)
        context = dut.CreateDefaultContext()
        for name, q_arm in zip(cell.names, q, strict=True):
            dut.GetInputPort(f"{name}_state").FixValue(
                context, np.concatenate([q_arm, np.zeros(7)])
            )
        dut.ExecuteInitializationEvents(context)
        c = dut.GetOutputPort("clearance").Eval(context)[0]
        assert c == cell.clearance(q=q)
        assert (c < ACTIVE) if near else (c > 0.3)


def test_the_weight_follows_the_clearance():
    assert clearance_weight(clearance=FAR) == 0.0
    assert clearance_weight(clearance=ACTIVE) == 0.0
    assert clearance_weight(clearance=FULL) == 1.0
    assert clearance_weight(clearance=-0.05) == 1.0
    assert clearance_weight(clearance=0.5 * (ACTIVE + FULL)) == pytest.approx(
        0.5
    )


@pytest.mark.parametrize(
    "clearance, share", [(FAR, 0.0), (0.5 * (ACTIVE + FULL), 0.5), (0.01, 1.0)]
)
def test_the_tools_lean_while_the_arms_are_near(clearance, share):
    """The markers 0.8 m apart (no lean by their distance): the lean is
    the clearance's share."""
    names = tuple(a.name for a in ARMS)
    dut = ToolLean(arms=names, full_axes=FULL_AXES)
    context = dut.CreateDefaultContext()
    dut.GetInputPort(f"{names[0]}_p_ClT").FixValue(context, [0.1, 0.0, 2.0])
    dut.GetInputPort(f"{names[1]}_p_ClT").FixValue(context, [0.9, 0.0, 2.0])
    dut.GetInputPort("clearance").FixValue(context, [clearance])
    assert dut.factor(context) == pytest.approx(share, abs=1e-12)


def test_the_lean_keeps_apart_arms_whose_markers_are_far(cell):
    """One fingertip far out, the other near its base, both at the
    midline: the markers are beyond the distance rule's reach, the
    vertical tools put the arms into each other, and the lean their
    clearance asks for keeps them 9 cm apart."""
    distance = np.linalg.norm(FINGERTIPS_W[0] - FINGERTIPS_W[1])
    assert lean_factor(distance=distance) == 0.0
    vertical = cell.clearance(q=_postures(VERTICAL))
    assert vertical < 0.0
    assert clearance_weight(clearance=vertical) == 1.0
    assert cell.clearance(q=_postures(FULL_AXES)) > 0.09


def test_the_park_controller_connects_the_clearance():
    from push_servo.park.diagram import BuildParkDiagram

    built = BuildParkDiagram(
        scenario=load_scenario(overrides=["perception.mode=projected"])
    )
    dot = built.diagram.GetGraphvizString(max_depth=3)
    assert "arm_clearance" in dot
    system = built.controller.GetSubsystemByName("arm_clearance")
    lean = built.controller.GetSubsystemByName("tool_lean")
    context = built.diagram.CreateDefaultContext()
    built.diagram.ExecuteInitializationEvents(context)
    c = system.GetOutputPort("clearance").Eval(
        system.GetMyContextFromRoot(context)
    )
    assert c[0] == system.cell.clearance(q=HOME)
    assert lean.GetInputPort("clearance").HasValue(
        lean.GetMyContextFromRoot(context)
    )


@pytest.mark.parametrize("pose", ["inward 0.3", "inward 0.45"])
def test_the_closing_shares_are_the_clearance_rate(cell, pose):
    """Each arm's share of the closing speed, summed, is minus the
    clearance's rate (finite differences of ``clearance``), and each share
    is that arm's alone: moving only one arm, the other's share is 0."""
    q = {"inward 0.3": _inward(0.3), "inward 0.45": _inward(0.45)}[pose]
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(3):
        v = [rng.uniform(-0.5, 0.5, 7) for _ in range(2)]
        c, closing = cell.clearance_and_closing(q=q, v=v)
        stepped = [qi + h * vi for qi, vi in zip(q, v, strict=True)]
        c_next = cell.clearance(q=stepped)
        assert -closing.sum() == pytest.approx((c_next - c) / h, abs=1e-4)
        assert np.abs(closing).max() > 1e-3
        for k in range(2):
            only = [v[i] if i == k else np.zeros(7) for i in range(2)]
            _, alone = cell.clearance_and_closing(q=q, v=only)
            assert alone[1 - k] == 0.0
            assert alone[k] == pytest.approx(closing[k], abs=1e-12)


def test_the_clearance_system_gives_the_closing_shares(cell):
    q, v = _inward(0.3), [np.full(7, 0.2), np.full(7, -0.1)]
    dut = ArmClearance(arms=ARMS)
    context = dut.CreateDefaultContext()
    for name, q_arm, v_arm in zip(cell.names, q, v, strict=True):
        dut.GetInputPort(f"{name}_state").FixValue(
            context, np.concatenate([q_arm, v_arm])
        )
    dut.ExecuteInitializationEvents(context)
    np.testing.assert_array_equal(
        dut.GetOutputPort("closing").Eval(context),
        cell.clearance_and_closing(q=q, v=v)[1],
    )
