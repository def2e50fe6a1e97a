"""The edge guard (``park.edge_guard``): a LIFT or ABOVE segment ends
where its marker comes near an image's edge, headed out."""

import dataclasses as dc

import numpy as np
import pytest
from park_test_helpers import HOME_MARKERS_W, START, Bench

from push_servo.park.edge_guard import (
    EDGE_RADII,
    apparent_radius_px,
    keep_in_view,
    leaves_view,
)
from push_servo.park.motion import start_segment
from push_servo.park.phases import Phase, initial_state
from push_servo.stereo.rig import project_points

RADIUS = 0.025


def test_leaves_view_needs_the_edge_near_and_the_end_beyond():
    size = (640, 480)
    kw = dict(size=size, margin=30.0, beyond=10.0)
    # Near the top edge, headed up: out.
    assert leaves_view(uv=(300, 20), uv_end=(300, -40), **kw)
    # Near it, headed down or along it: not out.
    assert not leaves_view(uv=(300, 20), uv_end=(300, 200), **kw)
    assert not leaves_view(uv=(300, 20), uv_end=(500, 20), **kw)
    # Headed up by less than ``beyond``: not out (a held marker).
    assert not leaves_view(uv=(300, 20), uv_end=(300, 12), **kw)
    # Far from the edge, headed up: not yet.
    assert not leaves_view(uv=(300, 200), uv_end=(300, -40), **kw)
    # The right and bottom edges.
    assert leaves_view(uv=(625, 200), uv_end=(700, 200), **kw)
    assert leaves_view(uv=(300, 470), uv_end=(300, 520), **kw)


def test_apparent_radius_is_the_pinhole_image_of_the_marker():
    bench = Bench()
    p = np.array([0.0, 0.0, 2.0])
    r_px = apparent_radius_px(rig=bench.rig, p_ClT=p, radius=RADIUS)
    edge_l, _ = project_points(rig=bench.rig, p_ClQ=p + [RADIUS, 0, 0])
    centre_l, _ = project_points(rig=bench.rig, p_ClQ=p)
    assert r_px == pytest.approx(
        max(edge_l[0] - centre_l[0], bench.rig.K_r[0, 0] * RADIUS / 2.0)
    )


def _setup_with_images(bench):
    width = bench.scenario.stereo_head.camera.width
    height = bench.scenario.stereo_head.camera.height
    models = dc.replace(
        bench.models, image_size=(width, height), marker_radius=RADIUS
    )
    return dc.replace(bench.setup, models=models)


def _lift_towards(bench, *, marker_W, end_W, phase):
    """A state in ``phase`` with the left arm's segment from ``marker_W``
    to ``end_W`` (world) just started, and the frame of that moment."""
    markers_W = HOME_MARKERS_W.copy()
    markers_W[0] = marker_W
    frame = bench.frame(t=1.0, pose=START, markers_W=markers_W)
    state = initial_state()
    state.phase = phase
    state.clock = 1.0
    for arm, p_W in zip(state.arms, markers_W, strict=True):
        start_segment(
            arm,
            start=bench.to_Cl(p_W),
            end=bench.to_Cl(p_W),
            clock=0.0,
            speed=None,
            min_time=0.5,
        )
    start_segment(
        state.arms[0],
        start=bench.to_Cl(marker_W),
        end=bench.to_Cl(end_W),
        clock=0.5,
        speed=None,
        min_time=2.0,
    )
    return frame, state


def _near_top_W(bench, *, rows_px):
    """A world point of the left image ``rows_px`` below its top edge, at
    the home marker's depth."""
    p = bench.to_Cl(HOME_MARKERS_W[0])
    uv = np.array([bench.rig.K_l[0, 2], rows_px])
    ray = np.linalg.solve(bench.rig.K_l, [uv[0], uv[1], 1.0])
    p_Cl = ray * p[2]
    return (bench.X_WCl @ p_Cl.reshape(3, 1)).ravel()


@pytest.mark.parametrize("phase", [Phase.LIFT, Phase.ABOVE])
def test_a_move_headed_out_of_the_image_ends_at_its_edge(phase):
    bench = Bench()
    setup = _setup_with_images(bench)
    p_W = _near_top_W(bench, rows_px=15.0)
    frame, state = _lift_towards(
        bench, marker_W=p_W, end_W=p_W + [0, 0, 0.3], phase=phase
    )
    r_px = apparent_radius_px(
        rig=bench.rig, p_ClT=frame.p_ClT[0], radius=RADIUS
    )
    assert 15.0 < EDGE_RADII * r_px  # Within the guard's margin.
    keep_in_view(frame, state, setup)
    arm = state.arms[0]
    # Held where the marker stands, from now.
    np.testing.assert_allclose(arm.p1, frame.p_ClT[0], atol=1e-12)
    np.testing.assert_allclose(arm.p0, frame.p_ClT[0], atol=1e-12)
    assert arm.t0 == state.clock
    # Held, the guard does not hold it again.
    t0 = arm.t0
    state.clock += 0.04
    keep_in_view(frame, state, setup)
    assert state.arms[0].t0 == t0


def test_moves_within_the_image_and_other_phases_are_left_alone():
    bench = Bench()
    setup = _setup_with_images(bench)
    near = _near_top_W(bench, rows_px=15.0)
    far = _near_top_W(bench, rows_px=200.0)
    cases = [
        (far, far + [0, 0, 0.05], Phase.LIFT),  # far from the edge
        (near, near - [0, 0, 0.2], Phase.LIFT),  # headed down, away
        (near, near + [0, 0, 0.3], Phase.DOWN),  # not a guarded phase
    ]
    for marker_W, end_W, phase in cases:
        frame, state = _lift_towards(
            bench, marker_W=marker_W, end_W=end_W, phase=phase
        )
        before = state.arms[0].p1.copy()
        keep_in_view(frame, state, setup)
        np.testing.assert_array_equal(state.arms[0].p1, before)
    # Without the image size the guard does nothing.
    frame, state = _lift_towards(
        bench, marker_W=near, end_W=near + [0, 0, 0.3], phase=Phase.LIFT
    )
    before = state.arms[0].p1.copy()
    keep_in_view(frame, state, bench.setup)
    np.testing.assert_array_equal(state.arms[0].p1, before)
