"""The top plane from the box's corners averaged while it stands still
(``park.still_box``), on synthetic frames with pixel noise."""

import dataclasses as dc

import numpy as np
from park_test_helpers import START, Bench, box_top_W, step_frame, step_until

from push_servo.park.phases import Phase, SupervisorState, initial_state
from push_servo.park.still_box import still_plane, track_still_box
from push_servo.park.top_plane import fit_top_plane
from push_servo.perception.still_mean import MAX_FRAMES, STILL_PX

NOISE_PX = 0.3


def _noisy(frame, rng):
    return dc.replace(
        frame,
        corners_left=frame.corners_left + rng.normal(0, NOISE_PX, (4, 2)),
        corners_right=frame.corners_right + rng.normal(0, NOISE_PX, (4, 2)),
    )


def _height_error(bench, plane):
    """The largest distance (m) from ``plane`` of the true top's corners
    pushed 0.1 m outwards (where the fingertips come down)."""
    top = box_top_W(pose=START, size=bench.size)
    centre = top.mean(axis=0)
    out = top + 0.1 * (top - centre) / np.linalg.norm(
        top - centre, axis=1, keepdims=True
    )
    p = bench.to_Cl(out)
    return float(np.abs(p @ plane.n - plane.d).max())


def test_the_mean_of_still_frames_gives_a_better_plane():
    bench = Bench()
    rng = np.random.default_rng(7)
    clean = bench.frame(t=0.0, pose=START)
    one, many = [], []
    for _ in range(200):
        state = SupervisorState()
        for _ in range(MAX_FRAMES):
            frame = _noisy(clean, rng)
            track_still_box(frame, state)
            if state.still_count == 1:
                single = fit_top_plane(
                    rig=bench.rig,
                    corners_left=frame.corners_left,
                    corners_right=frame.corners_right,
                )[0]
        assert state.still_count == MAX_FRAMES
        one.append(_height_error(bench, single))
        many.append(
            _height_error(
                bench, still_plane(rig=bench.rig, frame=frame, state=state)
            )
        )
    # sqrt(25) = 5 less noise; at least 3 times better at the median.
    assert np.median(many) < np.median(one) / 3.0


def test_a_box_that_moves_starts_the_mean_again():
    bench = Bench()
    state = SupervisorState()
    frame = bench.frame(t=0.0, pose=START)
    for _ in range(5):
        track_still_box(frame, state)
    assert state.still_count == 5
    # Within STILL_PX: averaged in.
    nudged = dc.replace(
        frame, corners_left=frame.corners_left + [0.9 * STILL_PX, 0.0]
    )
    track_still_box(nudged, state)
    assert state.still_count == 6
    moved = dc.replace(
        frame, corners_right=frame.corners_right + [0.0, 1.1 * STILL_PX]
    )
    track_still_box(moved, state)
    assert state.still_count == 1
    np.testing.assert_array_equal(state.still_right, moved.corners_right)
    np.testing.assert_array_equal(state.still_left, moved.corners_left)
    # A frame without the box in both images leaves the mean as it is.
    hidden = dc.replace(frame, box_valid=(True, False))
    track_still_box(hidden, state)
    assert state.still_count == 1


def test_the_approach_refits_the_plane_to_the_mean():
    """Through the supervisor's update: in ABOVE the plane is the fit to
    the mean of the frames so far, not to the frame's corners."""
    bench = Bench()
    rng = np.random.default_rng(3)
    state, _ = step_until(
        bench, initial_state(), lambda s: s.phase == Phase.ABOVE, t_max=5.0
    )
    t = state.t_last
    counts = []
    for _ in range(20):
        t += bench.setup.period
        clean = bench.frame(t=t, pose=START)
        noisy = _noisy(clean, rng)
        state = step_frame(
            bench,
            state,
            t=t,
            corners_left=noisy.corners_left,
            corners_right=noisy.corners_right,
        )
        counts.append(state.still_count)
        if state.phase != Phase.ABOVE:
            break
        expected = still_plane(rig=bench.rig, frame=noisy, state=state)
        np.testing.assert_allclose(state.plane_n, expected.n, atol=1e-12)
        assert abs(state.plane_d - expected.d) < 1e-12
        own = fit_top_plane(
            rig=bench.rig,
            corners_left=noisy.corners_left,
            corners_right=noisy.corners_right,
        )[0]
        assert abs(state.plane_d - own.d) > 1e-9
    assert counts[-1] > counts[0] >= 2
