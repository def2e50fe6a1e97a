"""Robustness to the camera-to-robot rotation error (P2 sec. III-F: about
20 % tolerated). With the online estimate off the controller keeps a prior
E degrees off (stability as defined in push_servo/track/robustness.py).
benchmarks/bench_track_robustness.py bisects the largest stable E: 52.5 to
62 deg over three seeds (axes). Here two points: one well inside, one well
beyond; and the online estimate of the default run stays below the
inside point throughout."""

from push_servo.track.robustness import check_stability

E_INSIDE = 30.0  # deg, stable for every seed of the benchmark
E_BEYOND = 90.0  # deg, diverges within a second for every seed


def test_rotation_error_well_inside_is_stable():
    result = check_stability(error_deg=E_INSIDE, seed=0, duration=6.0)
    assert result.stable, result
    assert result.rms_mm < 10.0, result


def test_rotation_error_well_beyond_is_unstable():
    result = check_stability(error_deg=E_BEYOND, seed=0, duration=6.0)
    assert not result.stable, result
    assert result.diverged, result


def test_online_estimate_stays_below_the_tolerated_error(default_run):
    est = default_run.report["rotation_estimate"]
    # The first fit comes within 1.5 s of the start (the arm has moved
    # 1.5 rad along the circle by then).
    assert est["first_fit_time"] is not None
    assert est["first_fit_time"] < 1.5
    assert est["max_after_first_fit_deg"] < E_INSIDE, est
    # And each head move is followed by a refit within 1.5 s.
    assert all(d is not None and d < 1.5 for d in est["refit_delay_s"]), est
