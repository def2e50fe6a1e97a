"""The ``default`` campaign distribution redraws a head whose images do
not show the box and both markers (``park.campaign.draw_default``)."""

from push_servo.park.campaign import campaign_scenario
from push_servo.park.fair_setup import detection_problem


def test_a_head_that_cannot_see_a_marker_is_redrawn():
    """Seed 6169's first head has the right camera's marker on the image
    border at the goal (the episode waited 5 s and failed, never seen):
    the draw takes the next head, which sees everything."""
    dut, drawn = campaign_scenario(seed=6169)
    assert drawn["redraws"] >= 1
    assert detection_problem(scenario=dut) == ""


def test_a_head_that_sees_everything_is_kept():
    """Seed 1's first head sees everything: nothing is redrawn, so the
    seeded campaign's draws are those it was measured on."""
    dut, drawn = campaign_scenario(seed=1)
    assert drawn["redraws"] == 0
    assert detection_problem(scenario=dut) == ""
    assert drawn["head_shift_m"] <= dut.campaign.head_shift_m
