"""The arms' reach as the controller estimates it (``park.reach``) and the
planner's use of it (issue 14: no arm asked beyond its reach)."""

import copy
import math

import numpy as np
import pytest
from park_test_helpers import Bench
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RigidTransform, RotationMatrix

from push_servo.park.fair_setup import HOME_MARKERS
from push_servo.park.phases import polar_gains
from push_servo.park.planner import Refused, plan
from push_servo.park.reach import (
    MAX_REACH,
    ArmBase,
    arm_base,
    horizontal_reach,
    levelled_bases,
    reach_test,
    sheared_bases,
)
from push_servo.park.top_plane import fit_top_plane, point_above
from push_servo.pushing.box_rotation import rotated_point
from push_servo.pushing.pushing_points import object_to_image
from push_servo.scene.builder import MakeArmControlPlant, X_WBase
from push_servo.scene.scenario import Scenario, StereoHeadConfig
from push_servo.scene.stereo_head import stereo_camera_poses
from push_servo.stereo.nominal_model import true_rig
from push_servo.stereo.rig import perturb_rig, project_points
from push_servo.stereo.triangulation import triangulate_points

RNG_SEED = 7


def _random_rotation(rng) -> RotationMatrix:
    q = rng.normal(size=4)
    return RotationMatrix(Quaternion(q / np.linalg.norm(q)))


def test_the_base_and_the_reach_follow_from_the_marker_and_the_arm():
    """With the true rotation, ``arm_base`` recovers the base's origin from
    the marker's point and the nominal arm's forward kinematics, and
    ``horizontal_reach`` is the distance from the base's z axis."""
    rng = np.random.default_rng(RNG_SEED)
    arm = Scenario().arms[0]
    plant = MakeArmControlPlant(arm_config=arm)
    context = plant.CreateDefaultContext()
    marker = plant.GetFrameByName("marker")
    for _ in range(5):
        q = np.asarray(arm.q0) + rng.uniform(-0.5, 0.5, size=7)
        plant.SetPositions(context, q)
        p_BT = marker.CalcPoseInWorld(context).translation()
        X_ClB = RigidTransform(_random_rotation(rng), rng.normal(size=3))
        dut = arm_base(
            p_ClT=X_ClB @ p_BT,
            R_ClB=X_ClB.rotation().matrix().ravel(),
            p_BT=p_BT,
        )
        np.testing.assert_allclose(dut.p_ClB, X_ClB.translation(), atol=1e-12)
        p_B = rng.uniform(-1.0, 1.0, size=(10, 3))
        reach = horizontal_reach(base=dut, p_Cl=(X_ClB @ p_B.T).T)
        np.testing.assert_allclose(
            reach, np.hypot(p_B[:, 0], p_B[:, 1]), atol=1e-12
        )


@pytest.mark.parametrize("error_deg", [5.0, 20.0])
def test_the_rotation_error_enters_through_the_way_from_the_marker(
    error_deg,
):
    """A wrong rotation estimate moves the reach of a point by at most
    the way from the marker to the point times the chord of the error,
    whatever the arm's own length."""
    rng = np.random.default_rng(RNG_SEED)
    X_ClB = RigidTransform(_random_rotation(rng), [0.2, -0.1, 2.0])
    p_BT = np.array([0.6, 0.1, 0.3])
    p_ClT = X_ClB @ p_BT
    axis = rng.normal(size=3)
    R_error = RotationMatrix(
        AngleAxis(math.radians(error_deg), axis / np.linalg.norm(axis))
    )
    R_hat = (R_error @ X_ClB.rotation()).matrix()
    dut = arm_base(p_ClT=p_ClT, R_ClB=R_hat, p_BT=p_BT)
    p_B = p_BT + rng.uniform(-0.4, 0.4, size=(200, 3))
    p_Cl = (X_ClB @ p_B.T).T
    error = np.abs(
        horizontal_reach(base=dut, p_Cl=p_Cl) - np.hypot(p_B[:, 0], p_B[:, 1])
    )
    bound = (
        np.linalg.norm(p_Cl - p_ClT, axis=1)
        * 2
        * math.sin(math.radians(error_deg) / 2)
    )
    assert np.all(error <= bound + 1e-12)
    assert error.max() > 0.2 * bound.max()  # The bound is not idle.


def _bench_bases(bench: Bench) -> list[ArmBase]:
    """The true bases in the bench's left camera frame."""
    bases = []
    for arm in bench.scenario.arms:
        X_ClB = bench.X_ClW @ X_WBase(xy_yaw=arm.base_xy_yaw)
        R = X_ClB.rotation().matrix()
        bases.append(
            ArmBase(p_ClT=X_ClB.translation(), p_BT=np.zeros(3), A_ClB=R)
        )
    return bases


def _within_reach(bench, frame, height=0.0):
    plane, _ = fit_top_plane(
        rig=bench.rig,
        corners_left=frame.corners_left,
        corners_right=frame.corners_right,
    )
    test = reach_test(
        bases=_bench_bases(bench), rig=bench.rig, plane=plane, height=height
    )
    return test, plane


@pytest.mark.parametrize("height", [0.0, 0.04])
def test_the_reach_test_lifts_pixels_as_the_waypoints_are_made(height):
    """A pixel of the box top is tested where ``point_above`` puts the
    marker: in reach 1 cm inside ``MAX_REACH`` of the base, not 1 cm
    beyond it."""
    bench = Bench()
    frame = bench.frame(t=0.0, pose=bench.scenario.box.start)
    within_reach, plane = _within_reach(bench, frame, height)
    top = bench.scenario.box.size[2]
    base_W = np.array([*bench.scenario.arms[1].base_xy_yaw[:2], 0.0])
    for r, expected in ((MAX_REACH - 0.01, True), (MAX_REACH + 0.01, False)):
        bearing = math.radians(40.0)
        p_W = base_W + [r * math.cos(bearing), r * math.sin(bearing), top]
        uv, _ = project_points(rig=bench.rig, p_ClQ=bench.to_Cl(p_W[None]))
        p = point_above(rig=bench.rig, plane=plane, uv=uv[0], height=height)
        assert horizontal_reach(base=_bench_bases(bench)[1], p_Cl=p)[
            0
        ] == pytest.approx(r, abs=1e-6)
        assert within_reach(1, uv) is expected


def _plan(bench, pose, within_reach):
    frame = bench.frame(t=0.0, pose=pose)
    return plan(
        corners=frame.corners_left,
        H_IO=frame.H_IO,
        target_corners=bench.models.target_corners,
        p_arms=frame.markers,
        size=bench.size[:2],
        gains=polar_gains(bench.setup.config),
        config=bench.setup.config,
        may_turn=True,
        within_reach=within_reach,
    )


def _farthest_contact(bench, pose, move) -> float:
    """The farthest any arm is asked to push by ``move`` (m, true
    bases): a turn's contacts over its sweep, else the pushing points."""
    frame = bench.frame(t=0.0, pose=pose)
    _, plane = _within_reach(bench, frame)
    bases = _bench_bases(bench)
    if move.turn is not None:
        angle = move.turn.sense * move.turn.angle
        asked = [
            (i, rotated_point(p_obj=p, angle=a))
            for i, p in enumerate(move.turn.points)
            for a in np.linspace(0.0, angle, 9)
        ]
    else:
        asked = [(i, move.push.p_obj[k]) for i, k in enumerate(move.pushers)]
    reach = []
    for i, p in asked:
        uv = object_to_image(H_IO=frame.H_IO, p=p)
        p_Cl = point_above(rig=bench.rig, plane=plane, uv=uv, height=0.0)
        reach.append(horizontal_reach(base=bases[i], p_Cl=p_Cl)[0])
    return max(reach)


@pytest.mark.parametrize(
    "pose", [(0.74, 0.05, 10.0), (0.78, -0.05, 45.0), (0.72, 0.1, 0.0)]
)
def test_no_turn_is_planned_whose_contact_sweeps_out_of_reach(pose):
    """A box far out and turned: without the reach test the planner turns
    it with a couple whose contact the turn carries beyond an arm's
    reach (as wide seed 1011's right arm, asked 0.95 m out); with it, no
    such move is planned."""
    bench = Bench()
    frame = bench.frame(t=0.0, pose=pose)
    within_reach, _ = _within_reach(bench, frame)
    blind = _plan(bench, pose, None)
    assert not isinstance(blind, Refused)
    assert _farthest_contact(bench, pose, blind) > MAX_REACH + 0.02
    dut = _plan(bench, pose, within_reach)
    if not isinstance(dut, Refused):
        assert _farthest_contact(bench, pose, dut) <= MAX_REACH + 0.01


@pytest.mark.parametrize(
    "pose", [(0.52, 0.02, 93.0), (0.55, 0.05, 60.0), (0.5, -0.05, 130.0)]
)
def test_moves_within_reach_are_planned_as_before(pose):
    """Near the arms (the shipped starts) the reach test changes nothing:
    the same move, turn or push, with the same points."""
    bench = Bench()
    frame = bench.frame(t=0.0, pose=pose)
    within_reach, _ = _within_reach(bench, frame)
    blind = _plan(bench, pose, None)
    dut = _plan(bench, pose, within_reach)
    assert (dut.turn is None) == (blind.turn is None)
    np.testing.assert_array_equal(dut.push.to_vector(), blind.push.to_vector())
    if blind.turn is not None:
        np.testing.assert_array_equal(dut.turn.points, blind.turn.points)
        assert dut.turn.angle == blind.turn.angle


def _two_arm_cell():
    """The shipped cell's bases and home markers (cell frame)."""
    X_WB = [X_WBase(xy_yaw=arm.base_xy_yaw) for arm in Scenario().arms]
    return X_WB, HOME_MARKERS


def test_the_other_marker_maps_the_way_between_the_markers():
    """``sheared_bases`` changes each map just enough to carry the way
    between the markers (cell layout and forward kinematics) onto the way
    between their triangulated points, and leaves ways across it alone."""
    rng = np.random.default_rng(RNG_SEED)
    X_WB, p_WT = _two_arm_cell()
    R_ClW = _random_rotation(rng).matrix()
    R = [R_ClW @ X.rotation().matrix() for X in X_WB]
    # A sheared reconstruction: the way between the markers stretched
    # and bent off its line.
    p_ClT = np.array([R_ClW @ p for p in p_WT]) + [0.0, 0.0, 2.5]
    p_ClT[1] += 0.3 * (p_ClT[1] - p_ClT[0]) + rng.normal(0.0, 0.2, size=3)
    bases = [
        arm_base(p_ClT=p_ClT[i], R_ClB=R[i], p_BT=X_WB[i].inverse() @ p_WT[i])
        for i in range(2)
    ]
    dut = sheared_bases(bases=bases, X_WB=X_WB)
    for i, j in ((0, 1), (1, 0)):
        w = X_WB[i].inverse() @ p_WT[i] - X_WB[i].inverse() @ p_WT[j]
        np.testing.assert_allclose(
            dut[i].A_ClB @ w, p_ClT[i] - p_ClT[j], atol=1e-12
        )
        across = np.cross(w, rng.normal(size=3))
        np.testing.assert_allclose(
            dut[i].A_ClB @ across, R[i] @ across, atol=1e-12
        )
        np.testing.assert_array_equal(dut[i].p_ClT, p_ClT[i])


HEADS = [
    ([2.6, 0.6, 1.9], 0.14, 1700.0, 0.10),  # far, as wide seed 1003
    ([2.9, 0.0, 1.2], 0.10, 1500.0, 0.10),  # far and low
    ([1.3, 0.0, 1.35], 0.15, 826.0, 0.05),  # the shipped head
]
"""Head positions, baselines (m), focal lengths (px) and rig errors of
the reach-error tests."""


def _reach_errors(*, position, baseline, focal, error, draws=20, stale_deg=0.0):
    """|estimated - true| horizontal reach (m) of 40 points over the
    table per draw of the nominal rig (``perturb_rig`` as the scenario
    draws it), the rotation estimate exact: from the rotation alone, and
    with ``sheared_bases``. With ``stale_deg``, also with the rotation
    off by that about a random axis (a prior, or an estimate from before
    a head move), through ``sheared_bases`` and through
    ``levelled_bases`` (which reads no rotation; the top plane of a
    0.4 x 0.3 m box 0.15 m high fitted in the nominal rig)."""
    scenario = Scenario()
    camera = copy.copy(scenario.stereo_head.camera)
    camera.width, camera.height = 1024, 768
    head = StereoHeadConfig(
        position=position,
        look_at=[0.55, 0.0, 0.1],
        baseline=baseline,
        focal_px=focal,
        camera=camera,
    )
    X_LW = stereo_camera_poses(config=head)[0].inverse()
    rig = true_rig(config=head)
    X_WB, p_WT = _two_arm_cell()
    top = np.array(
        [[0.8, 0.15, 0.15], [0.4, 0.15, 0.15], [0.4, -0.15, 0.15]]
        + [[0.8, -0.15, 0.15]]
    )
    rng = np.random.default_rng(RNG_SEED)
    errors = ([], [], [], [])
    for _ in range(draws):
        nominal = perturb_rig(
            rig=rig, error=error, rng=rng, principal_point_error=error / 5
        )

        def seen(p_W, nominal=nominal):
            uv_l, uv_r = project_points(rig=rig, p_ClQ=(X_LW @ p_W.T).T)
            return triangulate_points(rig=nominal, uv_l=uv_l, uv_r=uv_r)

        tilts = [np.eye(3), np.eye(3)]
        if stale_deg:
            off = AngleAxis(math.radians(stale_deg), _unit(rng))
            tilts += [RotationMatrix(off).matrix()] * 2
        p_ClT = seen(p_WT)
        p_W = np.column_stack(
            [
                rng.uniform(0.35, 0.9, 40),
                rng.uniform(-0.35, 0.35, 40),
                rng.uniform(0.15, 0.3, 40),
            ]
        )
        p_Cl = seen(p_W)
        uv_l, uv_r = project_points(rig=rig, p_ClQ=(X_LW @ top.T).T)
        plane, _ = fit_top_plane(
            rig=nominal, corners_left=uv_l, corners_right=uv_r
        )
        for k, tilt in enumerate(tilts):
            bases = [
                arm_base(
                    p_ClT=p_ClT[i],
                    R_ClB=tilt @ (X_LW @ X_WB[i]).rotation().matrix(),
                    p_BT=X_WB[i].inverse() @ p_WT[i],
                )
                for i in range(2)
            ]
            b = (
                bases,
                sheared_bases(bases=bases, X_WB=X_WB),
                sheared_bases(bases=bases, X_WB=X_WB),
                levelled_bases(bases=bases, X_WB=X_WB, n_Cl=plane.n),
            )[k]
            for i in range(2):
                truth = np.hypot(*(p_W[:, :2] - X_WB[i].translation()[:2]).T)
                reach = horizontal_reach(base=b[i], p_Cl=p_Cl)
                errors[k].extend(np.abs(reach - truth))
    return tuple(np.array(e) for e in errors if e)


@pytest.mark.parametrize("position, baseline, focal, error", HEADS)
def test_the_other_marker_takes_out_the_rigs_shear(
    position, baseline, focal, error
):
    """The nominal rig's independent errors shear its reconstruction:
    with the exact rotation, the reach from the rotation alone is off by
    decimetres far from the head. Corrected by the other arm's marker,
    the median error is under a third of that and the 95th percentile
    under a half."""
    alone, corrected = _reach_errors(
        position=position, baseline=baseline, focal=focal, error=error
    )
    assert np.median(corrected) < np.median(alone) / 3
    assert np.percentile(corrected, 95) < np.percentile(alone, 95) / 2


def test_an_exact_rig_needs_no_correction():
    """With the nominal rig exact the reconstruction is rigid, and the
    corrected reach is the true reach, as the rotation alone gives it."""
    alone, corrected = _reach_errors(
        position=[2.6, 0.6, 1.9],
        baseline=0.14,
        focal=1700.0,
        error=0.0,
        draws=2,
    )
    assert alone.max() < 1e-9
    assert corrected.max() < 1e-9


@pytest.mark.parametrize("bad", ["across", "nan", "near"])
def test_a_bad_marker_point_leaves_the_bases_alone(bad):
    """A triangulated way between the markers that no shear explains
    (across the known way: the corrected map could not be inverted), a
    marker point that is not finite, or markers nearer than
    ``MIN_MARKER_SPAN``: ``sheared_bases`` keeps the rotation estimates."""
    X_WB, p_WT = _two_arm_cell()
    p_WT = np.array(p_WT, float)
    if bad == "near":
        p_WT[1] = p_WT[0] + [0.0, -0.05, 0.0]
    R = [RotationMatrix().matrix() for _ in range(2)]
    p_ClT = p_WT.copy()
    if bad == "across":
        p_ClT[1] = p_ClT[0] + [0.64, 0.0, 0.0]  # The cell's way is along y.
    if bad == "nan":
        p_ClT[1] = np.nan
    bases = [
        arm_base(p_ClT=p_ClT[i], R_ClB=R[i], p_BT=X_WB[i].inverse() @ p_WT[i])
        for i in range(2)
    ]
    dut = sheared_bases(bases=bases, X_WB=X_WB)
    for before, after in zip(bases, dut, strict=True):
        np.testing.assert_array_equal(after.A_ClB, before.A_ClB)


def _unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("position, baseline, focal, error", HEADS)
def test_the_level_table_and_the_markers_give_the_rotation(
    position, baseline, focal, error
):
    """levelled_bases takes each base's rotation from the top plane's
    normal (the world's up) and the way between the markers: with the
    servo's rotation 20 deg off (the wide prior's largest, or an estimate
    from before a head move) its reach errors are within 20 % (median)
    and 5 % (95th percentile) of those of the exact rotation, and its
    95th percentile under the stale rotation's by a third or more.
    Measured (median / 95th percentile, m; exact, stale, levelled): 2.6 m
    0.043 / 0.205, 0.043 / 0.286, 0.042 / 0.138; 2.9 m 0.049 / 0.256,
    0.068 / 1.080, 0.053 / 0.200; shipped 0.012 / 0.052, 0.026 / 0.097,
    0.013 / 0.054."""
    _, exact, stale, dut = _reach_errors(
        position=position,
        baseline=baseline,
        focal=focal,
        error=error,
        stale_deg=20.0,
    )
    assert np.median(dut) < 1.2 * np.median(exact)
    assert np.percentile(dut, 95) < 1.05 * np.percentile(exact, 95)
    assert np.percentile(dut, 95) < np.percentile(stale, 95) / 1.3


def test_an_exact_rig_gives_the_exact_level_rotation():
    """With the nominal rig exact the levelled reach is the true reach."""
    _, exact, _, dut = _reach_errors(
        position=[2.6, 0.6, 1.9],
        baseline=0.14,
        focal=1700.0,
        error=0.0,
        stale_deg=20.0,
        draws=2,
    )
    assert exact.max() < 1e-9
    assert dut.max() < 1e-9
