"""Features never seen: the supervisor gives up instead of waiting."""

from push_servo.park.episode import run_park_episode
from push_servo.scene.scenario import load_scenario


def test_markers_out_of_view_end_the_episode_at_the_wait_timeout():
    # Zoomed in so far that the tool markers at their home pose leave the
    # left image (their rows become negative); the box stays in view.
    scenario = load_scenario(
        overrides=["stereo_head.focal_px=900", "park.wait_timeout=2.0"]
    )
    report = run_park_episode(scenario=scenario, stream=None).report
    assert report["final_phase"] == "FAILED"
    assert report["plan_status"] == "not seen"
    assert report["sim_time_s"] < 3.0
    assert not report["success"]
    assert report["contacts"]["tool_box"]["samples"] == 0
