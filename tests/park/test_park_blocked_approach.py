"""A top plane placed too low sends the fingertips into the table: the
episode ends within seconds, named, instead of sitting in DOWN."""

import dataclasses as dc

import push_servo.park.still_box as still_box
from push_servo.park.episode import run_park_episode
from push_servo.park.phases import OUTCOME_TEXT, Outcome
from push_servo.scene.scenario import load_scenario

LOWER_M = 0.12  # the markers' targets 12 cm low: the tips hit the table


def test_an_approach_into_the_table_ends_blocked(monkeypatch):
    fit = still_box.fit_top_plane

    def misplaced(**kwargs):
        plane, corners = fit(**kwargs)
        # n . p = d, n towards the camera: lower the plane by LOWER_M.
        return dc.replace(plane, d=plane.d - LOWER_M), corners

    monkeypatch.setattr(still_box, "fit_top_plane", misplaced)
    scenario = load_scenario(overrides=["park.max_time=30"])
    report = run_park_episode(scenario=scenario, stream=None).report
    config = scenario.park
    assert report["final_phase"] == "FAILED"
    assert report["outcome"] == OUTCOME_TEXT[Outcome.APPROACH_BLOCKED]
    # The blocked move: its segment (minimum jerk, under 0.5 m at the
    # approach speed), settling, then the approach timeout; nothing like
    # the 30 s allowed.
    blocked = list(report["phase_times_s"])[-1]  # the phase before FAILED
    assert blocked in ("ABOVE", "DOWN", "CONTACT")
    segment = 1.875 * 0.5 / config.approach_speed
    limit = segment + config.segment_settle_time + config.approach_timeout
    spent = report["phase_times_s"][blocked]
    assert config.approach_timeout < spent < limit + 0.5
    assert report["sim_time_s"] < 15.0
    assert report["failure_reason"] is not None
