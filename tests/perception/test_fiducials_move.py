"""The target transfer through a move of the head (not a zoom).

The fiducials and the goal's box top are projected through the shipped
left camera before and after a move of the head; the transfer fitted to
the fiducials must carry the goal's corners to where the moved camera sees
them, to within their parallax above the table.
"""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from push_servo.park.fair_setup import FIDUCIALS, footprint
from push_servo.park.frame import transfer_zoom
from push_servo.perception.fiducials import (
    ZOOM_FIT_PX,
    TargetTransfer,
    order_fiducials,
    transfer_homography,
    zoom_transfer,
)
from push_servo.perception.projection import project_points
from push_servo.pushing.polar_state import apply_homography
from push_servo.scene.scenario import Scenario
from push_servo.scene.stereo_head import (
    camera_configs,
    intrinsic_matrix,
    stereo_camera_poses,
)

HEIGHT = 0.15
"""The goal's box top above the table (m)."""


def _views(*, rpy_deg, shift):
    """The ordered fiducials and the goal's top corners, before and after
    the head turns by ``rpy_deg`` about its own axes and shifts by
    ``shift`` (world)."""
    scenario = Scenario()
    head = scenario.stereo_head
    X_WC, _ = stereo_camera_poses(config=head)
    K = intrinsic_matrix(camera=camera_configs(config=head)[0])
    moved = RigidTransform(np.asarray(shift, float)) @ (
        X_WC @ RigidTransform(RollPitchYaw(np.radians(rpy_deg)), np.zeros(3))
    )
    box = scenario.box
    top = np.column_stack(
        [footprint(size=box.size, pose=box.goal), np.full(4, HEIGHT)]
    )
    fiducials = np.column_stack([FIDUCIALS, np.zeros(4)])
    out = []
    for pose in (X_WC, moved):
        f, _ = project_points(K=K, X_WC=pose, p_W=fiducials)
        c, depth = project_points(K=K, X_WC=pose, p_W=top)
        out.append((order_fiducials(points=f), c, depth))
    return out, K[0, 0]


@pytest.mark.parametrize(
    "rpy_deg, shift",
    [
        ([2.0, 4.0, 3.0], [0.0, 0.0, 0.0]),
        ([2.0, 4.0, 3.0], [0.02, -0.02, 0.01]),
        ([-6.0, 3.0, -8.0], [-0.03, 0.04, 0.0]),
    ],
)
def test_a_head_move_carries_the_goal_into_the_new_view(rpy_deg, shift):
    (before, after), f = _views(rpy_deg=rpy_deg, shift=shift)
    (target, corners_then, _), (current, corners_now, depth) = before, after
    # The zoom model cannot explain the move ...
    _, residual = zoom_transfer(target=target, current=current)
    assert residual > 3 * ZOOM_FIT_PX
    # ... the plane's map carries the goal to within its parallax.
    dut = transfer_homography(target=target, current=current)
    mapped = apply_homography(H=dut, p=corners_then)
    error = np.linalg.norm(mapped - corners_now, axis=1).max()
    parallax = f * np.linalg.norm(shift) * HEIGHT / depth.min() ** 2
    assert error <= 2.0 * parallax + 0.05
    zoomed, _ = zoom_transfer(target=target, current=current)
    zoom_error = np.linalg.norm(
        apply_homography(H=zoomed, p=corners_then) - corners_now, axis=1
    ).max()
    assert zoom_error > 3.0 * error + 1.0


def test_the_pairing_survives_a_new_first_fiducial():
    """The current fiducials given starting from another disc (an image
    turn can move which one the angle order starts at) pair up again."""
    (before, after), _ = _views(rpy_deg=[1.0, 2.0, 2.0], shift=[0, 0, 0])
    target, current = before[0], after[0]
    H = transfer_homography(target=target, current=current)
    for k in range(1, 4):
        dut = transfer_homography(
            target=target, current=np.roll(current, k, axis=0)
        )
        np.testing.assert_allclose(dut, H, atol=1e-9)


def test_a_zoom_keeps_the_zoom_model():
    (before, _), _ = _views(rpy_deg=[0, 0, 0], shift=[0, 0, 0])
    target = before[0]
    centre = np.array([320.0, 240.0])
    current = centre + 1.2 * (target - centre) + [0.2, -0.1]
    dut = transfer_homography(target=target, current=current)
    assert dut[0, 1] == 0.0 and dut[1, 0] == 0.0 and dut[2, 0] == 0.0
    assert dut[0, 0] == pytest.approx(1.2, abs=1e-9)


def test_the_transfer_averages_still_fiducials_and_follows_a_move():
    """Projected fiducials with 0.3 px of noise after a head move: the
    scale of the transfer steadies as the frames add up (the mean of the
    still fiducials), and a further move is taken at once."""
    (before, after), _ = _views(rpy_deg=[2.0, 4.0, 3.0], shift=[0.02, 0, 0])
    target, current = before[0], after[0]
    dut = TargetTransfer(
        target_fiducials=target, period=0.04, offset=0.0, pixels=True
    )
    context = dut.CreateDefaultContext()
    dut.GetInputPort("fiducials_valid").FixValue(context, [1.0])
    rng = np.random.default_rng(5)
    truth = transfer_homography(target=target, current=current)

    def scale_error(points):
        dut.GetInputPort("fiducials").FixValue(context, points.ravel())
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        H = np.asarray(dut.GetOutputPort("H_CT").Eval(context)).reshape(3, 3)
        return abs(transfer_zoom(H) / transfer_zoom(truth) - 1.0)

    errors = [
        scale_error(current + rng.normal(0, 0.3, current.shape))
        for _ in range(25)
    ]
    assert np.mean(errors[-5:]) < 0.4 * np.mean(errors[:3])
    # Another move: the first frame after it gives its transfer.
    (_, again), _ = _views(rpy_deg=[-3.0, 2.0, 0.0], shift=[0, 0.03, 0])
    scale_error(again[0])
    np.testing.assert_allclose(
        np.asarray(dut.GetOutputPort("H_CT").Eval(context)).reshape(3, 3),
        transfer_homography(target=target, current=again[0]),
        atol=1e-12,
    )
