"""The table guard (``park.table_guard``): a target that would take a
fingertip under ``FLOOR`` over the table is raised along the vertical,
from the arms' own forward kinematics."""

import dataclasses as dc

import numpy as np
import pytest
from park_test_helpers import HOME_MARKERS_W, START, Bench
from pydrake.math import RollPitchYaw

from push_servo.park.motion import start_segment
from push_servo.park.phases import Phase, initial_state
from push_servo.park.reach import ArmBase, arm_base
from push_servo.park.table_guard import (
    FLOOR,
    descent,
    fingertip_clearance,
    keep_off_table,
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


def test_descent_is_the_world_drop_of_the_way_through_the_base_map():
    base = _distorted_base(np.random.default_rng(1))
    R_WB = RollPitchYaw(0, 0, 0.4).ToRotationMatrix().matrix()
    for way_W in ([0.1, -0.05, -0.12], [0.0, 0.2, 0.04]):
        target = base.p_ClT + base.A_ClB @ (R_WB.T @ np.asarray(way_W))
        dut = descent(target=target, p_ClT=base.p_ClT, base=base, R_WB=R_WB)
        assert dut == pytest.approx(-way_W[2], abs=1e-12)


def _bench_setup(bench):
    X_WB = tuple(X_WBase(xy_yaw=a.base_xy_yaw) for a in bench.scenario.arms)
    return X_WB, dc.replace(
        bench.setup, models=dc.replace(bench.models, X_WB=X_WB)
    )


def _guarded(bench, *, phase, marker_W, end_W, bases=True):
    """The left arm's marker at ``marker_W`` and its target at ``end_W``
    (world) in ``phase``, the right arm held at its home; the state after
    the guard."""
    X_WB, setup = _bench_setup(bench)
    markers_W = HOME_MARKERS_W.copy()
    markers_W[0] = marker_W
    frame = bench.frame(t=1.0, pose=START, markers_W=markers_W)
    R_ClW = bench.X_ClW.rotation().matrix()
    frame.bases = (
        tuple(
            arm_base(
                p_ClT=p,
                R_ClB=R_ClW @ X.rotation().matrix(),
                p_BT=X.inverse() @ p_W,
            )
            for p, X, p_W in zip(frame.p_ClT, X_WB, markers_W, strict=True)
        )
        if bases
        else None
    )
    state = initial_state()
    state.phase = phase
    state.clock = 1.0
    for arm, p in zip(state.arms, frame.p_ClT, strict=True):
        start_segment(arm, start=p, end=p, clock=0.0, speed=None, min_time=0.5)
        arm.pd = p.copy()
    target = bench.to_Cl(end_W)
    if phase in (Phase.TURN, Phase.PUSH):
        state.arms[0].pd = target
    else:
        state.arms[0].p1 = target
    keep_off_table(frame, state, setup, phase=phase)
    return state


def _W(bench, p_Cl):
    return (bench.X_WCl @ np.asarray(p_Cl).reshape(3, 1)).ravel()


def _marker_at(bench, *, clearance):
    """The left home marker lowered so that its fingertip's underside
    stands ``clearance`` over the table."""
    d = bench.models.marker_above_fingertip + RADIUS
    p = HOME_MARKERS_W[0].copy()
    p[2] = d + clearance
    return p


@pytest.mark.parametrize("phase", [Phase.DOWN, Phase.CONTACT])
def test_a_low_fingertip_headed_lower_is_sent_up_to_the_floor(phase):
    bench = Bench()
    marker_W = _marker_at(bench, clearance=0.005)
    end_W = marker_W + [0.06, -0.03, -0.02]
    state = _guarded(bench, phase=phase, marker_W=marker_W, end_W=end_W)
    arm = state.arms[0]
    np.testing.assert_allclose(_W(bench, arm.p0), marker_W, atol=1e-9)
    np.testing.assert_allclose(
        _W(bench, arm.p1), marker_W + [0, 0, FLOOR - 0.005], atol=1e-9
    )
    assert arm.t0 == state.clock
    # The other arm is left alone.
    np.testing.assert_allclose(
        _W(bench, state.arms[1].p1), HOME_MARKERS_W[1], atol=1e-9
    )


def test_a_pushing_fingertips_desired_point_keeps_its_way_on_the_floor():
    bench = Bench()
    marker_W = _marker_at(bench, clearance=0.01)
    lead_W = marker_W + [0.015, 0.005, -0.02]
    state = _guarded(bench, phase=Phase.PUSH, marker_W=marker_W, end_W=lead_W)
    dut = _W(bench, state.arms[0].pd)
    np.testing.assert_allclose(dut[:2], lead_W[:2], atol=1e-9)
    d = bench.models.marker_above_fingertip + RADIUS
    assert dut[2] - d == pytest.approx(FLOOR, abs=1e-9)


def test_high_fingertips_rising_moves_and_no_bases_are_left_alone():
    bench = Bench()
    cases = [
        # Above the floor, headed down (any DOWN from the transit height).
        (Phase.DOWN, _marker_at(bench, clearance=0.1), [0.0, 0.0, -0.09]),
        # Under the floor, headed up (a LIFT after a push near the table).
        (Phase.LIFT, _marker_at(bench, clearance=0.005), [0.0, 0.0, 0.1]),
    ]
    for phase, marker_W, way in cases:
        end_W = marker_W + way
        state = _guarded(bench, phase=phase, marker_W=marker_W, end_W=end_W)
        np.testing.assert_allclose(
            _W(bench, state.arms[0].p1), end_W, atol=1e-9
        )
    marker_W = _marker_at(bench, clearance=0.005)
    end_W = marker_W - [0.0, 0.0, 0.02]
    state = _guarded(
        bench, phase=Phase.DOWN, marker_W=marker_W, end_W=end_W, bases=False
    )
    np.testing.assert_allclose(_W(bench, state.arms[0].p1), end_W, atol=1e-9)


def test_the_guard_does_not_run_away_with_a_wrong_base_map():
    """The base's map 20 deg off the truth (the prior, before the arm has
    moved) and 1.3 times too long: an arm that follows its segment's end
    in the true reconstruction, sent far across and below the floor,
    stops within a millimetre of it (the first version, which raised the
    end by the shortfall it predicted there, drove wide 1013's fingertip
    onto the table)."""
    bench = Bench()
    X_WB, setup = _bench_setup(bench)
    X = X_WB[0]
    R_ClB = bench.X_ClW.rotation().matrix() @ X.rotation().matrix()
    wrong = RollPitchYaw(0.25, -0.2, 0.1).ToRotationMatrix().matrix()
    A_ClB = 1.3 * wrong @ R_ClB
    p_W = _marker_at(bench, clearance=0.03)
    state = initial_state()
    state.phase = Phase.CONTACT
    end = bench.to_Cl(p_W + [0.3, 0.1, -0.08])
    for arm, q in zip(state.arms, (p_W, HOME_MARKERS_W[1]), strict=True):
        start_segment(
            arm,
            start=bench.to_Cl(q),
            end=bench.to_Cl(q),
            clock=0.0,
            speed=None,
            min_time=0.5,
        )
    state.arms[0].p1 = end
    lowest = np.inf
    for k in range(200):
        state.clock = 1.0 + 0.04 * k
        markers_W = np.array([p_W, HOME_MARKERS_W[1]])
        frame = bench.frame(t=state.clock, pose=START, markers_W=markers_W)
        frame.bases = tuple(
            ArmBase(p_ClT=p, p_BT=Xi.inverse() @ q, A_ClB=A_ClB)
            for p, Xi, q in zip(frame.p_ClT, X_WB, markers_W, strict=True)
        )
        keep_off_table(frame, state, setup, phase=Phase.CONTACT)
        # The arm moves a fifth of the way to its segment's end.
        p_W = p_W + 0.2 * (_W(bench, state.arms[0].p1) - p_W)
        clearance = fingertip_clearance(
            X_WB=X,
            p_BT=X.inverse() @ p_W,
            marker_above_fingertip=bench.models.marker_above_fingertip,
            radius=RADIUS,
        )
        lowest = min(lowest, clearance)
    assert lowest > FLOOR - 0.006, lowest
    assert abs(clearance - FLOOR) < 0.002, clearance
