"""The table guard (``park.table_guard``): a target that would take a
fingertip under ``FLOOR`` over the table is raised along the vertical,
from the arms' own forward kinematics."""

import dataclasses as dc

import numpy as np
import pytest
from park_test_helpers import HOME_MARKERS_W, START, Bench
from pydrake.math import RigidTransform, RollPitchYaw

from push_servo.park.motion import start_segment
from push_servo.park.phases import Phase, initial_state
from push_servo.park.reach import ArmBase, arm_base
from push_servo.park.table_guard import (
    FLOOR,
    fingertip_clearance,
    keep_off_table,
    raised_target,
)
from push_servo.scene.builder import MakeArmControlPlant, X_WBase

RADIUS = 0.02


def test_clearance_is_the_fingertips_underside_upright_and_lower_bound():
    """Through the nominal arm (base on the table at a yaw), the clearance
    is at most the fingertip sphere's true underside (equal with the tool
    upright: the marker straight above the fingertip)."""
    bench = Bench()
    arm = bench.scenario.arms[0]
    plant = MakeArmControlPlant(arm_config=arm)
    context = plant.CreateDefaultContext()
    X_WB = X_WBase(xy_yaw=arm.base_xy_yaw)
    d = bench.models.marker_above_fingertip
    marker = plant.GetFrameByName("marker")
    tip = plant.GetFrameByName("fingertip")
    rng = np.random.default_rng(0)
    gaps = []
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, size=plant.num_positions())
        plant.SetPositions(context, q)
        p_BT = marker.CalcPoseInWorld(context).translation()
        p_BF = tip.CalcPoseInWorld(context).translation()
        underside = (X_WB @ p_BF)[2] - RADIUS
        dut = fingertip_clearance(
            X_WB=X_WB, p_BT=p_BT, marker_above_fingertip=d, radius=RADIUS
        )
        assert dut <= underside + 1e-12
        gaps.append(underside - dut)
    assert max(gaps) > 1e-3  # tilted tools: a strict bound
    # Upright: the marker d straight above the fingertip's centre.
    p_BF = np.array([0.5, 0.1, 0.06])
    dut = fingertip_clearance(
        X_WB=X_WB,
        p_BT=p_BF + [0, 0, d],
        marker_above_fingertip=d,
        radius=RADIUS,
    )
    assert dut == pytest.approx((X_WB @ p_BF)[2] - RADIUS, abs=1e-12)


def _distorted_base(rng):
    """A base whose ways show in the reconstruction rotated, stretched by
    1.9 along one axis and sheared (a far head's nominal rig)."""
    R = RollPitchYaw(rng.uniform(-np.pi, np.pi, size=3)).ToRotationMatrix()
    S = np.diag([1.0, 1.0, 1.9]) + 0.2 * np.triu(np.ones((3, 3)), 1)
    return ArmBase(
        p_ClT=np.array([0.1, -0.2, 1.8]), p_BT=np.zeros(3), A_ClB=R.matrix() @ S
    )


def test_a_target_under_the_floor_ends_on_it_and_only_rises():
    rng = np.random.default_rng(1)
    base = _distorted_base(rng)
    R_WB = RollPitchYaw(0, 0, 0.4).ToRotationMatrix().matrix()
    p = base.p_ClT
    for way_W in ([0.1, -0.05, -0.12], [0.0, 0.2, -0.09]):
        target = p + base.A_ClB @ (R_WB.T @ np.asarray(way_W))
        clearance = 0.08  # the underside now
        dut = raised_target(
            target=target, p_ClT=p, base=base, R_WB=R_WB, clearance=clearance
        )
        new_way_W = R_WB @ np.linalg.solve(base.A_ClB, dut - p)
        # It ends on the floor, straight above where it was sent.
        assert clearance + new_way_W[2] == pytest.approx(FLOOR, abs=1e-12)
        np.testing.assert_allclose(new_way_W[:2], way_W[:2], atol=1e-12)
    # A target that leaves the fingertip above the floor is left alone.
    target = p + base.A_ClB @ (R_WB.T @ np.array([0.1, 0.0, -0.06]))
    dut = raised_target(
        target=target, p_ClT=p, base=base, R_WB=R_WB, clearance=0.08
    )
    np.testing.assert_array_equal(dut, target)


def _guarded(bench, *, phase, end_W, bases=True):
    """The left arm's target at ``end_W`` (world) in ``phase``, with the
    markers at their home, and the guard's result (the target, world)."""
    X_WB = tuple(X_WBase(xy_yaw=a.base_xy_yaw) for a in bench.scenario.arms)
    setup = dc.replace(bench.setup, models=dc.replace(bench.models, X_WB=X_WB))
    frame = bench.frame(t=1.0, pose=START, markers_W=HOME_MARKERS_W)
    R_ClW = bench.X_ClW.rotation().matrix()
    frame.bases = (
        tuple(
            arm_base(
                p_ClT=p,
                R_ClB=R_ClW @ X.rotation().matrix(),
                p_BT=X.inverse() @ p_W,
            )
            for p, X, p_W in zip(frame.p_ClT, X_WB, HOME_MARKERS_W, strict=True)
        )
        if bases
        else None
    )
    state = initial_state()
    state.phase = phase
    for arm, p in zip(state.arms, frame.p_ClT, strict=True):
        start_segment(arm, start=p, end=p, clock=0.0, speed=None, min_time=1.0)
        arm.pd = p.copy()
    target = bench.to_Cl(end_W)
    if phase in (Phase.TURN, Phase.PUSH):
        state.arms[0].pd = target
    else:
        state.arms[0].p1 = target
    keep_off_table(frame, state, setup, phase=phase)
    arm = state.arms[0]
    out = arm.pd if phase in (Phase.TURN, Phase.PUSH) else arm.p1
    return (bench.X_WCl @ out.reshape(3, 1)).ravel(), state


@pytest.mark.parametrize("phase", [Phase.DOWN, Phase.CONTACT, Phase.PUSH])
def test_a_move_towards_the_table_stops_at_the_floor(phase):
    bench = Bench()
    d = bench.models.marker_above_fingertip + RADIUS
    end_W = HOME_MARKERS_W[0] + [0.05, -0.03, 0.0]
    end_W[2] = d - 0.02  # the fingertip 2 cm into the table
    dut, state = _guarded(bench, phase=phase, end_W=end_W)
    np.testing.assert_allclose(dut[:2], end_W[:2], atol=1e-9)
    assert dut[2] - d == pytest.approx(FLOOR, abs=1e-9)
    # The other arm, held above the floor, is left alone.
    np.testing.assert_allclose(
        (bench.X_WCl @ state.arms[1].p1.reshape(3, 1)).ravel(),
        HOME_MARKERS_W[1],
        atol=1e-9,
    )


def test_targets_above_the_floor_or_without_the_bases_are_left_alone():
    bench = Bench()
    d = bench.models.marker_above_fingertip + RADIUS
    above = HOME_MARKERS_W[0] + [0.05, 0.0, 0.0]
    above[2] = d + FLOOR + 0.01
    dut, _ = _guarded(bench, phase=Phase.DOWN, end_W=above)
    np.testing.assert_allclose(dut, above, atol=1e-9)
    under = above - [0.0, 0.0, 0.05]
    dut, _ = _guarded(bench, phase=Phase.DOWN, end_W=under, bases=False)
    np.testing.assert_allclose(dut, under, atol=1e-9)


def test_the_base_pose_enters_through_the_cells_layout():
    """A base standing 0.1 m lower than the table puts the same marker
    0.1 m lower over it (``X_WB``'s height is the table's in the base
    frame)."""
    base_low = RigidTransform([0.0, 0.0, -0.1])
    p_BT = np.array([0.5, 0.0, 0.3])
    high = fingertip_clearance(
        X_WB=RigidTransform(),
        p_BT=p_BT,
        marker_above_fingertip=0.075,
        radius=0.02,
    )
    low = fingertip_clearance(
        X_WB=base_low, p_BT=p_BT, marker_above_fingertip=0.075, radius=0.02
    )
    assert high - low == pytest.approx(0.1, abs=1e-12)
