"""The scorer's definitions (push_servo/track/report.py, robustness.py),
on hand-made signals."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from push_servo.track.report import (
    recovery_time,
    report_windows,
    rotation_angle_deg,
    window_stats,
)
from push_servo.track.robustness import relative_frobenius_error


def test_report_windows_of_the_p2_schedule():
    assert report_windows(change_times=[4.0, 7.0], end=10.0) == [
        (2.0, 4.0, "settled"),
        (4.0, 6.0, "transient"),
        (6.0, 7.0, "settled"),
        (7.0, 9.0, "transient"),
        (9.0, 10.0, "settled"),
    ]


def test_report_windows_ignore_changes_after_the_end():
    assert report_windows(change_times=[4.0, 7.0], end=5.0) == [
        (2.0, 4.0, "settled"),
        (4.0, 5.0, "transient"),
    ]
    assert report_windows(change_times=[], end=1.5) == []


def test_window_stats_of_norms():
    t = np.arange(0.0, 1.0, 0.1)
    err = np.zeros((10, 3))
    err[:, 1] = np.arange(10)
    stats = window_stats(t=t, err=err, start=0.25, stop=0.55)
    assert stats["max"] == pytest.approx(5.0)
    assert stats["rms"] == pytest.approx(np.sqrt((9 + 16 + 25) / 3))
    assert window_stats(t=t, err=err, start=2.0, stop=3.0)["rms"] is None


def test_recovery_time():
    t = np.round(np.arange(0.0, 5.0, 0.01), 10)
    err = np.full_like(t, 0.002)
    # A bump above 5 mm from 1.0 to 1.3 s, and a short one at 1.6 s.
    err[(t >= 1.0) & (t < 1.3)] = 0.008
    err[np.isclose(t, 1.6)] = 0.006
    assert recovery_time(t=t, err=err, t_change=1.0, t_end=5.0) == (
        pytest.approx(0.61)
    )
    # Never above the threshold: recovered at once.
    assert recovery_time(t=t, err=err, t_change=2.0, t_end=5.0) == 0.0
    # Still above at the end: not recovered.
    err[t >= 4.5] = 0.01
    assert recovery_time(t=t, err=err, t_change=2.0, t_end=5.0) is None


def test_rotation_angle():
    R = RotationMatrix(RollPitchYaw(0.3, -0.2, 1.0)).matrix()
    turn = RotationMatrix.MakeZRotation(np.deg2rad(12.0)).matrix()
    angle = rotation_angle_deg(R_a=turn @ R, R_b=R)
    assert angle == pytest.approx([12.0])


def test_relative_frobenius_error():
    # P2's "20 %" read as |R_hat - R|_F / |R|_F is about 14 deg.
    assert relative_frobenius_error(error_deg=14.1) == pytest.approx(
        0.2, abs=0.002
    )
