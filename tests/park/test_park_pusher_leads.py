"""pusher_leads: the common and turning parts of the pushers' leads."""

import numpy as np
import pytest

from push_servo.park.push_phase import pusher_leads

R_X = [0.14, -0.14]


def _hold(*, turn, steps=50, start=0.008, max_lead=0.01):
    """A box that does not move: each update starts from the leads the
    last one applied. Returns the applied leads after every update."""
    leads, turn_leads = np.full(2, start), np.zeros(2)
    history = []
    for _ in range(steps):
        leads, turn_leads = pusher_leads(
            leads=leads,
            turn_leads=turn_leads,
            turn=turn,
            r_x=R_X,
            max_lead=max_lead,
        )
        history.append(leads.copy())
    return np.array(history)


def test_a_lagging_box_keeps_its_common_lead():
    """With the leading pusher at the cap, the common part stays put (it
    drained to minus several centimetres when it was taken from the
    applied leads)."""
    history = _hold(turn=0.1)
    assert np.all(history <= 0.01 + 1e-12)
    # Leading pusher at the cap, the other behind by its own turn part.
    assert history[-1] == pytest.approx([0.01, 0.008 - 0.014])
    assert np.ptp(history, axis=0) == pytest.approx([0.0, 0.0], abs=1e-12)


def test_uncapped_leads_differ_by_the_turn_times_the_lever():
    leads, turn_leads = pusher_leads(
        leads=[0.002, 0.004],
        turn_leads=[0.0, 0.0],
        turn=0.02,
        r_x=R_X,
        max_lead=0.01,
    )
    assert leads == pytest.approx([0.003 + 0.0028, 0.003 - 0.0028])
    assert turn_leads == pytest.approx([0.0028, -0.0028])


def test_without_a_turn_the_leads_are_equal_and_capped():
    leads, turn_leads = pusher_leads(
        leads=[0.015, 0.011],
        turn_leads=[0.0, 0.0],
        turn=0.0,
        r_x=R_X,
        max_lead=0.01,
    )
    assert leads == pytest.approx([0.01, 0.01])
    assert turn_leads == pytest.approx([0.0, 0.0])
