"""BoxContactTracker: the box top predicted from the pushers while hidden
in contact (issue 14)."""

import math

import numpy as np

from push_servo.park.phases import MOVES, TOUCHING, Phase
from push_servo.perception.box_tracker import (
    MAX_PREDICTION_S,
    BoxContactTracker,
    rigid_motion_2d,
)
from push_servo.pushing.polar_state import apply_homography, canonical_corners

SIZE = (0.40, 0.30)
# A perspective view of the top face: metric object -> image.
H_IO = np.array([[600.0, 40.0, 320.0], [-30.0, 520.0, 240.0], [0.2, -0.3, 1.0]])
MARKERS_OBJ = np.array([[-0.1, -0.17], [0.1, -0.17]])  # behind the -y face
PERIOD = 0.04
TURN, PUSH, DOWN, ABOVE = Phase.TURN, Phase.PUSH, Phase.DOWN, Phase.ABOVE
PHASES = dict(contact_phases=TOUCHING, approach_phases=MOVES)


def _moved(angle, shift):
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s], [s, c]])
    corners = apply_homography(
        H=H_IO, p=canonical_corners(size=SIZE) @ R.T + shift
    )
    markers = apply_homography(H=H_IO, p=MARKERS_OBJ @ R.T + shift)
    return corners, markers


def test_rigid_motion_from_two_points():
    rng = np.random.default_rng(0)
    for _ in range(20):
        angle = rng.uniform(-math.pi, math.pi)
        t = rng.normal(size=2)
        c, s = math.cos(angle), math.sin(angle)
        R = np.array([[c, -s], [s, c]])
        a = rng.normal(size=(2, 2))
        R_hat, t_hat = rigid_motion_2d(points_then=a, points_now=a @ R.T + t)
        np.testing.assert_allclose(R_hat, R, atol=1e-12)
        np.testing.assert_allclose(t_hat, t, atol=1e-12)


class _Bench:
    def __init__(self):
        self.dut = BoxContactTracker(
            box_size=SIZE, period=PERIOD, offset=0.0, **PHASES
        )
        self.context = self.dut.CreateDefaultContext()
        self.t = 0.0

    def frame(self, *, phase, corners=None, markers, markers_valid=True):
        dut, ctx = self.dut, self.context
        seen = corners is not None
        corners = np.zeros((4, 2)) if corners is None else corners
        dut.GetInputPort("box_corners").FixValue(ctx, corners.ravel())
        dut.GetInputPort("box_valid").FixValue(ctx, [float(seen)])
        dut.GetInputPort("markers").FixValue(ctx, np.ravel(markers))
        dut.GetInputPort("markers_valid").FixValue(
            ctx, np.full(4, float(markers_valid))
        )
        dut.GetInputPort("phase").FixValue(ctx, [float(phase)])
        self.t += PERIOD
        ctx.SetTime(self.t)
        update = dut.EvalUniquePeriodicDiscreteUpdate(ctx)
        ctx.SetDiscreteState(update)
        return (
            np.array(dut.GetOutputPort("box_corners").Eval(ctx)).reshape(4, 2),
            dut.GetOutputPort("box_valid").Eval(ctx)[0] > 0.5,
            dut.GetOutputPort("predicted").Eval(ctx)[0] > 0.5,
        )


def test_a_box_hidden_in_contact_is_predicted_from_the_pushers():
    bench = _Bench()
    corners, markers = _moved(0.0, np.zeros(2))
    out, valid, predicted = bench.frame(
        phase=PUSH, corners=corners, markers=markers
    )
    np.testing.assert_array_equal(out, corners)
    assert valid and not predicted
    # Hidden while the pushers carry it 4 cm on and turn it 10 deg.
    for k in range(1, 11):
        truth, markers = _moved(math.radians(k), np.array([0.0, 0.004 * k]))
        out, valid, predicted = bench.frame(phase=PUSH, markers=markers)
        assert valid and predicted
        np.testing.assert_allclose(out, truth, atol=1e-6)


def test_no_prediction_outside_contact_nor_without_markers():
    bench = _Bench()
    corners, markers = _moved(0.0, np.zeros(2))
    bench.frame(phase=PUSH, corners=corners, markers=markers)
    _, valid, _ = bench.frame(phase=PUSH, markers=markers, markers_valid=False)
    assert not valid
    bench = _Bench()
    bench.frame(phase=ABOVE, corners=corners, markers=markers)
    _, valid, _ = bench.frame(phase=ABOVE, markers=markers)
    assert not valid


def test_the_prediction_ends_after_its_time():
    bench = _Bench()
    corners, markers = _moved(0.0, np.zeros(2))
    bench.frame(phase=TURN, corners=corners, markers=markers)
    steps = int(round(MAX_PREDICTION_S / PERIOD))
    for _ in range(steps - 1):
        _, valid, _ = bench.frame(phase=TURN, markers=markers)
        assert valid
    for _ in range(2):
        _, valid, _ = bench.frame(phase=TURN, markers=markers)
    assert not valid


def test_a_box_hidden_since_the_approach_is_where_it_was_seen():
    bench = _Bench()
    corners, markers_far = _moved(0.0, np.zeros(2))
    bench.frame(phase=DOWN, corners=corners, markers=markers_far + 30.0)
    bench.frame(phase=DOWN, markers=markers_far + 10.0)  # hidden
    # First touch: the box has not moved; the memory is taken now.
    out, valid, predicted = bench.frame(phase=TURN, markers=markers_far)
    assert valid and predicted
    np.testing.assert_allclose(out, corners, atol=1e-9)
    truth, markers = _moved(math.radians(5.0), np.zeros(2))
    out, valid, _ = bench.frame(phase=TURN, markers=markers)
    assert valid
    np.testing.assert_allclose(out, truth, atol=1e-6)


def test_it_names_itself():
    dut = BoxContactTracker(box_size=SIZE, period=PERIOD, offset=0, **PHASES)
    assert dut.get_name() == "box_tracker"
