"""The couple's middle contact moves towards the arms to be reached."""

import math

import numpy as np
import pytest

from push_servo.park.couple_turn import COUPLE_SHIFTS, couple_turn
from push_servo.pushing.box_rotation import couple_contacts, rotated_point
from push_servo.pushing.polar_state import apply_homography
from push_servo.pushing.pushing_points import object_to_image
from push_servo.scene.scenario import ParkConfig

SIZE = (0.40, 0.30)
# Seen from above: metres -> pixels, v down.
H_DOWN = np.array([[0.0, -600.0, 320.0], [-600.0, 0.0, 600.0], [0, 0, 1.0]])
ANGLE = math.radians(10.0)


def _view():
    c, s = math.cos(math.radians(100.0)), math.sin(math.radians(100.0))
    H_IO = H_DOWN @ np.array([[c, -s, 0.58], [s, c, -0.03], [0, 0, 1.0]])
    p_arms = apply_homography(
        H=H_DOWN, p=np.array([[0.42, 0.32], [0.42, -0.32]])
    )
    return H_IO, p_arms


def _farthest(*, H_IO, points, arm):
    """How far (px) the contact of ``arm`` gets from its marker over the
    turn (start, half-way, end), as ``couple_turn`` tests it."""
    _, p_arms = _view()
    along = [
        rotated_point(p_obj=points[arm], angle=a) for a in (0, ANGLE / 2, ANGLE)
    ]
    uv = object_to_image(H_IO=H_IO, p=np.array(along))
    return float(np.max(np.linalg.norm(uv - p_arms[arm], axis=1)))


@pytest.mark.parametrize("shift", COUPLE_SHIFTS[1:])
def test_the_first_couple_the_arms_reach_is_taken(shift):
    H_IO, p_arms = _view()
    config = ParkConfig()
    kw = dict(H_IO=H_IO, size=SIZE, p_arms=p_arms, sense=1)
    couples = {
        s: couple_contacts(
            corner_margin=config.turn_corner_margin, shift=s, **kw
        )
        for s in COUPLE_SHIFTS
    }
    # The middle pusher's arm reaches just as far as this shift's contact
    # (and the end pusher's arm everything): the couple of that shift.
    middle = int(np.argmin(np.abs(couples[0.0].torques())))
    limit = _farthest(H_IO=H_IO, points=couples[shift].points, arm=middle)

    def within_reach(arm, uv):
        if arm != middle:
            return True
        return bool(
            np.all(np.linalg.norm(uv - p_arms[arm], axis=1) <= limit + 1e-6)
        )

    dut = couple_turn(
        H_IO=H_IO,
        size=SIZE,
        p_arms=p_arms,
        angle=ANGLE,
        config=config,
        within_reach=within_reach,
    )
    assert dut is not None
    np.testing.assert_allclose(dut.points, couples[shift].points)
    # Each shift brings the middle contact nearer its arm; none reaches
    # nearer than the largest shift: no turn.
    reach = [
        _farthest(H_IO=H_IO, points=couples[s].points, arm=middle)
        for s in COUPLE_SHIFTS
    ]
    assert np.all(np.diff(reach) < 0.0)

    def never(arm, uv):
        return arm != middle or bool(
            np.all(np.linalg.norm(uv - p_arms[arm], axis=1) < reach[-1] - 1.0)
        )

    assert (
        couple_turn(
            H_IO=H_IO,
            size=SIZE,
            p_arms=p_arms,
            angle=ANGLE,
            config=config,
            within_reach=never,
        )
        is None
    )
