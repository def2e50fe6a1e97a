"""The world's up in the nominal reconstruction (``park.vertical``): the
supervisor raises its waypoints along it, not along the top plane's
normal, which a rig with the nominal models' errors tilts."""

import dataclasses as dc
import math

import numpy as np
from park_test_helpers import START, Bench
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from push_servo.park.approach import wait_step
from push_servo.park.phases import Phase, initial_state
from push_servo.park.reach import ArmBase, arm_base
from push_servo.park.top_plane import fit_top_plane
from push_servo.park.vertical import estimated_up
from push_servo.scene.builder import X_WBase
from push_servo.scene.scenario import StereoHeadConfig
from push_servo.scene.stereo_head import stereo_camera_poses
from push_servo.stereo.nominal_model import true_rig
from push_servo.stereo.rig import perturb_rig, project_points
from push_servo.stereo.triangulation import triangulate_points

# A far head low over the table (as the wide campaign draws them).
HEAD = StereoHeadConfig(
    position=[2.2, -0.9, 1.2], look_at=[0.6, 0.0, 0.0], baseline=0.14
)
BOX_TOP = np.array([[0.45, -0.15], [0.75, -0.15], [0.75, 0.15], [0.45, 0.15]])
HEIGHT = 0.15


def _base(R_ClB) -> ArmBase:
    return ArmBase(p_ClT=np.zeros(3), p_BT=np.zeros(3), A_ClB=R_ClB)


def _angle(a, b) -> float:
    cos = abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(min(1.0, cos)))


def test_the_true_rotations_give_the_cameras_up():
    """With each base's rotation exact, the estimate is the world's up in
    the camera frame, whatever the bases' yaws; it is turned to the
    fallback's side."""
    X_WL, _ = stereo_camera_poses(config=HEAD)
    R_LW = X_WL.rotation().inverse()
    X_WB = [
        RigidTransform(RollPitchYaw(0, 0, yaw), [-0.15, y, 0])
        for yaw, y in ((0.3, 0.35), (-0.2, -0.35))
    ]
    bases = [_base((R_LW @ X.rotation()).matrix()) for X in X_WB]
    up_L = R_LW @ np.array([0.0, 0.0, 1.0])
    dut = estimated_up(bases=bases, X_WB=X_WB, fallback=up_L)
    np.testing.assert_allclose(dut, up_L, atol=1e-12)
    flipped = estimated_up(bases=bases, X_WB=X_WB, fallback=-up_L)
    np.testing.assert_allclose(flipped, -up_L, atol=1e-12)


def test_without_bases_the_fallback_is_kept():
    n = np.array([0.0, -0.6, -0.8])
    np.testing.assert_array_equal(
        estimated_up(bases=None, X_WB=(), fallback=n), n
    )


def test_a_vertical_way_keeps_its_direction_and_the_top_plane_tilts():
    """Over 20 rigs with the wide campaign's errors (10 %), reconstructed
    from the true images: a vertical way at the box comes out within a
    few degrees of the camera's true up, the top face's fitted normal
    several times farther off (the reason the waypoints are not raised
    along it)."""
    X_WL, _ = stereo_camera_poses(config=HEAD)
    R_LW = X_WL.rotation().inverse()
    X_LW = X_WL.inverse()
    rig = true_rig(config=HEAD)
    up_L = R_LW @ np.array([0.0, 0.0, 1.0])
    top = np.column_stack([BOX_TOP, np.full(4, HEIGHT)])
    centre = top.mean(axis=0)
    plane_errors, up_errors = [], []
    rng = np.random.default_rng(3)
    for _ in range(20):
        nominal = perturb_rig(
            rig=rig, error=0.10, rng=rng, principal_point_error=0.02
        )

        way = np.array([centre, centre + [0, 0, 1e-3]])
        uv_l, uv_r = project_points(rig=rig, p_ClQ=(X_LW @ way.T).T)
        p = triangulate_points(rig=nominal, uv_l=uv_l, uv_r=uv_r)
        vertical = p[1] - p[0]
        uv_l, uv_r = project_points(rig=rig, p_ClQ=(X_LW @ top.T).T)
        plane, _ = fit_top_plane(
            rig=nominal, corners_left=uv_l, corners_right=uv_r
        )
        plane_errors.append(_angle(plane.n, vertical))
        up_errors.append(_angle(up_L, vertical))
    assert np.median(up_errors) < 5.0
    assert np.median(plane_errors) > 3.0 * np.median(up_errors)


def test_the_first_move_rises_along_the_servos_up():
    """WAIT's first move ends each marker ``transit_height`` over the top
    plane along the up the servos' rotation estimates give (here the
    true rotations turned 12 deg about the left camera's x axis), not
    along the plane's normal: the two ends stand that height times the
    angle's chord apart."""
    ends = {}
    for tilt_deg in (0.0, 12.0):
        bench = Bench()
        X_WB = tuple(X_WBase(xy_yaw=a.base_xy_yaw) for a in bench.scenario.arms)
        bench.setup = dc.replace(
            bench.setup, models=dc.replace(bench.models, X_WB=X_WB)
        )
        tilt = RotationMatrix.MakeXRotation(math.radians(tilt_deg))
        frame = bench.frame(t=0.0, pose=START)
        bases = tuple(
            arm_base(
                p_ClT=p,
                R_ClB=(tilt @ bench.X_ClW.rotation() @ X.rotation()).matrix(),
                p_BT=np.zeros(3),
            )
            for p, X in zip(frame.p_ClT, X_WB, strict=True)
        )
        state, phase = wait_step(
            dc.replace(frame, bases=bases), initial_state(), bench.setup
        )
        assert phase == Phase.ABOVE
        ends[tilt_deg] = np.array([arm.p1 for arm in state.arms])
    height = bench.setup.transit_height
    chord = 2.0 * height * math.sin(math.radians(12.0) / 2.0)
    np.testing.assert_allclose(
        np.linalg.norm(ends[12.0] - ends[0.0], axis=1), chord, rtol=1e-6
    )
