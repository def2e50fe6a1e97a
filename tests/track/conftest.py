"""Fixtures of the track tests: one closed-loop run of the default track
scenario through the real cameras and OpenCV, shared by the session (it
costs about 25 s of wall time for 10 s simulated)."""

import pytest

from push_servo.scene.scenario import DIAGRAMS_DIR, load_scenario
from push_servo.track.run import simulate_track


@pytest.fixture(scope="session")
def default_run():
    """The default track run: w = 1 rad/s, 20 % inertia error, 5 % rig
    error, rotation prior 10 deg off, head moved at 4 s and 7 s."""
    scenario = load_scenario(filename=DIAGRAMS_DIR / "track.yaml")
    assert not scenario.track.synthetic_features
    assert scenario.controller.estimate_rotation
    return simulate_track(scenario=scenario, progress=False)
