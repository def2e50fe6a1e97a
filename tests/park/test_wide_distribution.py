"""The ``wide`` campaign distribution (issue 14): its draws lie in their
ranges, pass the fairness checks, are counted when redrawn and repeat for
a seed; the checks refuse what they name."""

import dataclasses as dc
import math

import numpy as np
import pytest

from push_servo.park.campaign import campaign_scenario
from push_servo.park.ceiling import ideal_episode
from push_servo.park.fair_setup import HOME_MARKERS, footprint, setup_problem
from push_servo.park.wide_distribution import RANGES
from push_servo.scene.scenario import CampaignConfig, Scenario
from push_servo.scene.stereo_head import stereo_camera_poses

SEEDS = range(900, 906)  # not campaign seeds


@pytest.fixture(scope="module")
def draws():
    base = Scenario()
    base.campaign = CampaignConfig(kind="wide")
    return [campaign_scenario(seed=seed, base=base) for seed in SEEDS]


def _within(value, bounds, tol=1e-9):
    return bounds[0] - tol <= value <= bounds[1] + tol


def test_draws_lie_in_their_ranges(draws):
    r = RANGES
    for scenario, drawn in draws:
        head, box = scenario.stereo_head, scenario.box
        centre = 0.5 * (np.add(box.start[:2], box.goal[:2]))
        offset = np.asarray(head.position) - np.r_[centre, 0.0]
        distance = np.linalg.norm(offset)
        elevation = math.degrees(math.asin(offset[2] / distance))
        azimuth = math.degrees(math.atan2(offset[1], offset[0]))
        assert _within(distance, r.distance)
        assert _within(elevation, r.elevation)
        assert abs(azimuth) <= r.azimuth + 1e-9
        assert abs(head.roll_deg) <= r.roll
        assert _within(head.baseline, r.baseline)
        size = (head.camera.width, head.camera.height)
        assert size in r.resolutions
        long, short = max(box.size[:2]), min(box.size[:2])
        assert _within(long, r.side) and _within(short, r.side)
        assert _within(long / short, r.aspect)
        assert _within(box.size[2], r.height)
        assert _within(box.mass, r.mass)
        assert _within(box.mu_table, r.mu_table)
        assert _within(box.mu_fingertip, r.mu_fingertip)
        assert _within(drawn["offset_m"], r.offset)
        d = np.linalg.norm(np.subtract(box.goal[:2], box.start[:2]))
        assert d == pytest.approx(drawn["offset_m"])
        assert abs(box.start[2] - box.goal[2]) <= r.yaw
        c = scenario.controller
        assert _within(c.rig_error, r.rig_error)
        assert _within(c.inertia_error, r.inertia_error)
        assert 0.0 <= c.rotation_prior_error_deg <= r.rotation_prior
        # A head move or a zoom comes with the fiducials.
        if head.moves or head.zooms:
            assert scenario.fiducials
        for move in head.moves:
            assert _within(np.linalg.norm(move.translation), r.head_shift)


def test_the_focal_length_gives_the_drawn_span(draws):
    for scenario, drawn in draws:
        head, box = scenario.stereo_head, scenario.box
        X_WL, _ = stereo_camera_poses(config=head)
        points = [
            np.column_stack(
                [footprint(size=box.size, pose=p), np.full(4, box.size[2])]
            )
            for p in (box.start, box.goal)
        ]
        p_W = np.vstack(points + [HOME_MARKERS])
        p_C = (p_W - X_WL.translation()) @ X_WL.rotation().matrix()
        u = head.focal_px * p_C[:, 0] / p_C[:, 2]
        span = (u.max() - u.min()) / head.camera.width
        assert span == pytest.approx(drawn["span"], rel=1e-9)
        assert _within(span, RANGES.span)


def test_every_draw_is_fair_and_its_redraws_are_counted(draws):
    for scenario, drawn in draws:
        assert setup_problem(scenario=scenario) == ""
        assert drawn["redraws"] == sum(drawn["redrawn"].values())
    # The checks do refuse: some draw was redrawn.
    assert sum(d["redraws"] for _, d in draws) > 0


def test_a_seed_gives_the_same_draw():
    base = Scenario()
    base.campaign = CampaignConfig(kind="wide")
    a, da = campaign_scenario(seed=SEEDS[0], base=base)
    b, db = campaign_scenario(seed=SEEDS[0], base=base)
    assert da == db and a.box == b.box
    assert a.stereo_head.position == b.stereo_head.position


def test_the_checks_name_what_they_refuse(draws):
    scenario, _ = draws[0]

    def at(start, goal, **head):
        box = dc.replace(
            scenario.box, size=[0.3, 0.3, 0.15], start=start, goal=goal
        )
        moved = dc.replace(scenario.stereo_head, moves=[], zooms=[], **head)
        return dc.replace(scenario, box=box, stereo_head=moved, fiducials=False)

    fair = at([0.55, 0.0, 0.0], [0.65, 0.0, 0.0])
    assert setup_problem(scenario=fair) == ""
    off = at([0.55, 0.0, 0.0], [1.5, 0.0, 0.0])
    assert setup_problem(scenario=off) == "the box off the table"
    beside = at([0.6, 0.4, 0.0], [0.7, 0.4, 0.0])
    assert setup_problem(scenario=beside) == "the box not between the arms"
    near = at([0.45, 0.0, 0.0], [0.55, 0.0, 0.0])
    assert (
        setup_problem(scenario=near)
        == "the face towards the arms is too near their bases"
    )
    back = at([0.7, 0.0, 0.0], [0.55, 0.0, 0.0])
    assert setup_problem(scenario=back) == "the goal is not away from the arms"
    narrow = at(
        [0.55, 0.0, 0.0],
        [0.65, 0.0, 0.0],
        focal_px=20 * scenario.stereo_head.focal_px,
    )
    assert setup_problem(scenario=narrow) == "a feature out of view"


def test_feasible_only_redraws_what_ideal_pushers_cannot_park():
    """campaign.feasible_only: the wide draw of seed 907 is a task that
    ideal pushers with the arms' reach cannot park (park.ceiling: the
    planner refuses it); with the option it is redrawn, counted under
    its reason, and the task drawn instead is one they park."""
    plain_base, feasible_base = Scenario(), Scenario()
    plain_base.campaign = CampaignConfig(kind="wide")
    feasible_base.campaign = CampaignConfig(kind="wide", feasible_only=True)
    plain, plain_drawn = campaign_scenario(seed=907, base=plain_base)
    dut, drawn = campaign_scenario(seed=907, base=feasible_base)
    assert not ideal_episode(scenario=plain).parked
    assert not any(k.startswith("beyond") for k in plain_drawn["redrawn"])
    beyond = {
        k: v for k, v in drawn["redrawn"].items() if k.startswith("beyond")
    }
    assert sum(beyond.values()) >= 1
    assert drawn["redraws"] == sum(drawn["redrawn"].values())
    ideal = ideal_episode(scenario=dut)
    assert ideal.parked and drawn["ideal_moves"] == ideal.moves
    assert dut.box != plain.box
