"""ProjectedFeatures (perception.mode: projected) against the rendered path.

The same plant states are rendered (the scene diagram of
``BuildSceneDiagram``) and run through the OpenCV detectors, and projected
(a scene without cameras, with a ``ProjectedFeatures`` per camera, noise
off): the projected features must lie within 1 px of the detected ones
where both are valid, and their validity must agree. Then the system
(ports, timing, noise and hold) and the default episode with projected
features. The plain functions are in test_projected_features_maths.py.
"""

import dataclasses as dc
from functools import cache

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from push_servo.images import rgb_array
from push_servo.park.diagram import project_target, render_target_image
from push_servo.park.target import target_from_image
from push_servo.perception.box_detection import detect_box_top
from push_servo.perception.fiducials import (
    TargetTransfer,
    detect_fiducials,
    transfer_homography,
)
from push_servo.perception.projected_features import (
    AddProjectedFeatures,
    ProjectedFeatures,
)
from push_servo.perception.projection import PATCH_CORNER, box_top_reason
from push_servo.perception.sampling import DEFAULT_PERIOD
from push_servo.perception.tool_detection import detect_markers
from push_servo.scene.arm_ik import solve_fingertip_ik
from push_servo.scene.builder import (
    AddScene,
    BuildSceneDiagram,
    MakeArmControlPlant,
    X_WBase,
    X_WBox,
)
from push_servo.scene.scenario import Scenario, ZoomStep

SIDES = ("left", "right")
ARMS = ("iiwa_left", "iiwa_right")
OCCLUDED = (1.0, 2.0)
BOX_XY = [0.55, 0.0, 0.0]  # Far face at x = 0.35.


def _scenario() -> Scenario:
    scenario = Scenario()
    scenario.fiducials = True
    scenario.recording.enabled = False
    scenario.occluder = dc.replace(
        scenario.occluder, start=OCCLUDED[0], stop=OCCLUDED[1]
    )
    return scenario


@cache
def _ik(name: str, p_WF: tuple) -> np.ndarray:
    arm = next(a for a in Scenario().arms if a.name == name)
    result = solve_fingertip_ik(
        plant=MakeArmControlPlant(arm_config=arm),
        p_WF=list(p_WF),
        X_WBase=X_WBase(xy_yaw=arm.base_xy_yaw),
    )
    assert result.success, (name, p_WF)
    return result.q


def _both(left, right):
    return {
        "iiwa_left": _ik("iiwa_left", left),
        "iiwa_right": _ik("iiwa_right", right),
    }


# (name, box (x, y, yaw) or None for the start, arms' q or None, time).
FRAMES = [
    ("start", None, None, 0.0),
    ("goal", "goal", None, 0.0),
    (
        "markers free",
        BOX_XY,
        lambda: _both((0.55, 0.25, 0.3), (0.55, -0.25, 0.3)),
        0.0,
    ),
    # The pushing posture: each marker cut by the box top below and its rod
    # above.
    (
        "pushing",
        BOX_XY,
        lambda: _both((0.33, 0.08, 0.075), (0.33, -0.08, 0.08)),
        0.0,
    ),
    # The left marker hidden behind the box.
    (
        "marker hidden",
        BOX_XY,
        lambda: _both((0.33, 0.08, 0.03), (0.33, -0.08, 0.075)),
        0.0,
    ),
    ("occluder", None, None, 0.5 * sum(OCCLUDED)),
]
# A tool over the box's far corner. The detector recovers the hidden
# corner from the two edges' lines, and so does the projection (one hidden
# corner, not the patch's, with its edges seen).
CORNER_HIDDEN = [
    (
        "corner hidden",
        BOX_XY,
        lambda: _both((0.4, 0.14, 0.2), (0.33, -0.08, 0.075)),
        0.0,
    ),
]


@pytest.fixture(scope="module")
def both_modes():
    """Per frame and camera: the detections in the rendered image and the
    projected frame (noise off) of the same plant state."""
    scenario = _scenario()
    rendered = BuildSceneDiagram(scenario=scenario)
    r_root = rendered.diagram.CreateDefaultContext()
    r_plant = rendered.scene.plant
    r_context = r_plant.GetMyContextFromRoot(r_root)
    q_default = r_plant.GetPositions(r_context)

    builder = DiagramBuilder()
    scene = AddScene(
        builder=builder, scenario=dc.replace(scenario, cameras_enabled=False)
    )
    duts = {
        side: AddProjectedFeatures(
            builder=builder,
            scene=scene,
            scenario=scenario,
            side=side,
            period=DEFAULT_PERIOD,
            offset=0.0,
            pixel_noise_px=0.0,
        )
        for side in SIDES
    }
    diagram = builder.Build()
    p_root = diagram.CreateDefaultContext()
    p_plant = scene.plant
    box_body = r_plant.GetBodyByName("box")
    rows = []
    for name, box, arms, t in FRAMES + CORNER_HIDDEN:
        r_root.SetTime(t)
        p_root.SetTime(t)
        r_plant.SetPositions(r_context, q_default)
        if box is not None:
            xy = scenario.box.goal if box == "goal" else box
            r_plant.SetFreeBodyPose(
                r_context, box_body, X_WBox(xy_yaw=xy, height=0.15)
            )
        for arm in rendered.scene.arms:
            if arms is not None:
                q = arms()[arm.config.name]
                r_plant.SetPositions(r_context, arm.iiwa, q)
        p_plant.SetPositions(
            p_plant.GetMyContextFromRoot(p_root),
            r_plant.GetPositions(r_context),
        )
        for side in SIDES:
            camera = rendered.diagram.GetSubsystemByName(f"{side}_camera")
            rgb = rgb_array(
                camera.color_image_output_port().Eval(
                    camera.GetMyContextFromRoot(r_root)
                )
            )
            dut = duts[side]
            context = dut.GetMyContextFromRoot(p_root)
            frame = dut.project(
                query=dut.GetInputPort("query_object").Eval(context),
                X_WH=dut.GetInputPort("X_WH").Eval(context),
                t=t,
            )
            rows.append(
                dict(
                    frame=name,
                    where=f"{name} {side}",
                    box=detect_box_top(rgb=rgb),
                    markers=detect_markers(rgb=rgb),
                    fiducials=detect_fiducials(rgb=rgb),
                    projected=frame,
                )
            )
    return rows


def _pairs(rows, frames=FRAMES):
    """(where, feature, detected valid, projected valid, pixel error) on
    ``frames``."""
    names = {frame[0] for frame in frames}
    for row in rows:
        if row["frame"] not in names:
            continue
        frame, where = row["projected"], row["where"]
        box = row["box"]
        ok = frame.box_reason == ""
        error = (
            np.abs(box.corners - frame.corners).max()
            if box.valid and ok
            else None
        )
        yield where, "box", box.valid, ok, error
        for name in ARMS:
            detection = row["markers"][name]
            uv, reason = frame.markers[name]
            ok = reason == ""
            error = (
                np.linalg.norm(detection.centre - uv)
                if detection.valid and ok
                else None
            )
            yield where, name, detection.valid, ok, error
        fiducials = row["fiducials"]
        ok = frame.fiducials_reason == ""
        error = (
            np.abs(fiducials - frame.fiducials).max()
            if fiducials is not None and ok
            else None
        )
        yield where, "fiducials", fiducials is not None, ok, error


def test_projected_within_1px_of_detected(both_modes):
    errors = [e for *_, e in _pairs(both_modes) if e is not None]
    assert len(errors) >= 30, len(errors)
    worst = max(errors)
    print(f"max pixel difference {worst:.2f} px over {len(errors)} features")
    assert worst < 1.0, worst


def test_validity_agrees(both_modes):
    pairs = list(_pairs(both_modes))
    disagree = [
        (where, feature, detected, projected)
        for where, feature, detected, projected, _ in pairs
        if detected != projected
    ]
    print(f"validity agrees on {len(pairs) - len(disagree)} of {len(pairs)}")
    assert not disagree, disagree
    # Both kinds occur: features seen and features hidden.
    assert {p for *_, p, _ in pairs} == {True, False}


def test_each_hiding_is_seen_by_both(both_modes):
    by = {(w, f): (d, p) for w, f, d, p, _ in _pairs(both_modes)}
    for side in SIDES:
        assert by[f"marker hidden {side}", "iiwa_left"] == (False, False)
        assert by[f"marker hidden {side}", "iiwa_right"] == (True, True)
        for feature in ("box", *ARMS, "fiducials"):
            assert by[f"occluder {side}", feature] == (False, False)


def test_a_hidden_corner_is_recovered_by_both(both_modes):
    rows = [r for r in both_modes if r["frame"] == "corner hidden"]
    assert rows
    for row in rows:
        frame, box = row["projected"], row["box"]
        assert box.valid and frame.box_reason == "", row["where"]
        assert np.abs(box.corners - frame.corners).max() < 1.0, row["where"]
    # The rest of these frames agree too.
    for where, feature, detected, projected, error in _pairs(
        both_modes, CORNER_HIDDEN
    ):
        assert detected == projected, (where, feature)
        assert error is None or error < 1.0, (where, feature, error)


def test_two_hidden_corners_or_the_patch_corner_hide_the_box():
    corners = np.array([[100, 100], [300, 100], [300, 300], [100, 300.0]])
    common = dict(
        corners_uv=corners,
        corners_depth=np.ones(4),
        facing=True,
        edges_visible=np.ones((4, 8), bool),
        face_visible=0.95,
        patch_uv=corners[0] + np.array([[5, 5], [25, 5], [25, 25], [5, 25.0]]),
        patch_visible=1.0,
        image_size=(640, 480),
    )
    one = np.ones(4, bool)
    assert box_top_reason(corners_visible=one, **common) == ""
    other = one.copy()
    other[2] = False
    assert box_top_reason(corners_visible=other, **common) == ""
    patch = one.copy()
    patch[PATCH_CORNER] = False
    assert box_top_reason(corners_visible=patch, **common) == (
        "a corner is hidden"
    )
    two = other.copy()
    two[1] = False
    assert box_top_reason(corners_visible=two, **common) == (
        "a corner is hidden"
    )


# --- the system ------------------------------------------------------------


@pytest.fixture(scope="module")
def system():
    """A scene without cameras and its left ProjectedFeatures (noise 0.3)."""
    scenario = Scenario()
    builder = DiagramBuilder()
    scene = AddScene(
        builder=builder, scenario=dc.replace(scenario, cameras_enabled=False)
    )
    dut = AddProjectedFeatures(
        builder=builder,
        scene=scene,
        scenario=scenario,
        side="left",
        period=DEFAULT_PERIOD,
        offset=0.002,
        pixel_noise_px=0.3,
    )
    return builder.Build(), scene, dut


def _update(dut, context):
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))


def test_ports_names_and_timing(system):
    _, _, dut = system
    assert dut.get_name() == "left_projected_features"
    assert ".. pydrake_system::" in ProjectedFeatures.__doc__
    inputs = [dut.get_input_port(i).get_name() for i in range(2)]
    assert inputs == ["query_object", "X_WH"]
    outputs = {
        dut.get_output_port(i).get_name(): dut.get_output_port(i).size()
        for i in range(dut.num_output_ports())
    }
    assert outputs == {
        "corners": 8,
        "centroid": 2,
        "valid": 1,
        "iiwa_left_marker": 2,
        "iiwa_left_marker_valid": 1,
        "iiwa_right_marker": 2,
        "iiwa_right_marker_valid": 1,
    }
    timing = dut.GetUniquePeriodicDiscreteUpdateAttribute()
    assert timing.period_sec() == pytest.approx(DEFAULT_PERIOD)
    assert timing.offset_sec() == pytest.approx(0.002)


def test_noise_and_hold_on_invalid(system):
    diagram, scene, dut = system
    root = diagram.CreateDefaultContext()
    context = dut.GetMyContextFromRoot(root)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0
    np.testing.assert_array_equal(dut.GetOutputPort("corners").Eval(context), 0)
    _update(dut, context)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0
    corners = dut.GetOutputPort("corners").Eval(context).copy()
    marker = dut.GetOutputPort("iiwa_left_marker").Eval(context).copy()
    frame = dut.project(
        query=dut.GetInputPort("query_object").Eval(context),
        X_WH=dut.GetInputPort("X_WH").Eval(context),
        t=0.0,
    )
    error = corners - frame.corners.ravel()
    assert 0 < np.abs(error).max() < 5 * 0.3
    # The box out of view: invalid, the corners held; the markers still
    # seen.
    plant = scene.plant
    plant.SetFreeBodyPose(
        plant.GetMyContextFromRoot(root),
        plant.GetBodyByName("box"),
        X_WBox(xy_yaw=[3.0, 0.0, 0.0], height=0.15),
    )
    root.SetTime(DEFAULT_PERIOD)
    _update(dut, context)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 0.0
    np.testing.assert_array_equal(
        dut.GetOutputPort("corners").Eval(context), corners
    )
    assert dut.GetOutputPort("iiwa_left_marker_valid").Eval(context)[0] == 1.0
    moved = dut.GetOutputPort("iiwa_left_marker").Eval(context)
    assert 0 < np.abs(moved - marker).max() < 3.0  # A new noise draw.


def test_target_transfer_on_pixels_holds_when_unseen():
    target = np.array([[100.0, 50.0], [500.0, 60.0], [520.0, 300.0], [90, 310]])
    dut = TargetTransfer(
        target_fiducials=target, period=DEFAULT_PERIOD, offset=0.0, pixels=True
    )
    assert [dut.get_input_port(i).get_name() for i in range(2)] == [
        "fiducials",
        "fiducials_valid",
    ]
    context = dut.CreateDefaultContext()
    current = 1.1 * (target - [320.0, 240.0]) + [321.0, 239.0]
    dut.GetInputPort("fiducials").FixValue(context, current.ravel())
    dut.GetInputPort("fiducials_valid").FixValue(context, [1.0])
    _update(dut, context)
    H = dut.GetOutputPort("H_CT").Eval(context).reshape(3, 3)
    np.testing.assert_allclose(
        H, transfer_homography(target=target, current=current), atol=1e-12
    )
    np.testing.assert_allclose(H[0, 0], 1.1)
    assert dut.GetOutputPort("fiducials_seen").Eval(context)[0] == 1.0
    dut.GetInputPort("fiducials").FixValue(context, np.zeros(8))
    dut.GetInputPort("fiducials_valid").FixValue(context, [0.0])
    _update(dut, context)
    np.testing.assert_array_equal(
        dut.GetOutputPort("H_CT").Eval(context).reshape(3, 3), H
    )
    assert dut.GetOutputPort("fiducials_seen").Eval(context)[0] == 0.0


@pytest.mark.parametrize("fiducials", [False, True])
def test_projected_target_matches_the_rendered_target(fiducials):
    """The target of projected mode (no rendering) against the one detected
    in the rendered target image."""
    scenario = Scenario()
    scenario.fiducials = fiducials
    rendered = target_from_image(
        target_image=render_target_image(scenario=scenario),
        box_size=scenario.box.size[:2],
    )
    projected = project_target(scenario=scenario)
    assert np.abs(projected.corners - rendered.corners).max() < 1.0
    if fiducials:
        assert np.abs(projected.fiducials - rendered.fiducials).max() < 1.0
    else:
        assert projected.fiducials is None and rendered.fiducials is None


def test_projected_fiducials_follow_a_zoom():
    """The true intrinsics follow the zoom: the transfer measured on the
    projected fiducials is the zoom's scale."""
    scenario = Scenario()
    scenario.fiducials = True
    scenario.stereo_head.zooms = [
        ZoomStep(time=0.05, duration=0.01, focal_scale=1.15)
    ]
    builder = DiagramBuilder()
    scene = AddScene(
        builder=builder, scenario=dc.replace(scenario, cameras_enabled=False)
    )
    dut = AddProjectedFeatures(
        builder=builder,
        scene=scene,
        scenario=scenario,
        side="left",
        period=DEFAULT_PERIOD,
        offset=0.0,
        pixel_noise_px=0.0,
    )
    root = builder.Build().CreateDefaultContext()
    context = dut.GetMyContextFromRoot(root)
    frames = []
    for t in (0.0, 0.2):
        root.SetTime(t)
        frames.append(
            dut.project(
                query=dut.GetInputPort("query_object").Eval(context),
                X_WH=dut.GetInputPort("X_WH").Eval(context),
                t=t,
            )
        )
    assert all(f.fiducials_reason == "" for f in frames)
    H = transfer_homography(
        target=frames[0].fiducials, current=frames[1].fiducials
    )
    assert H[0, 0] == pytest.approx(1.15, abs=1e-9)


# --- the default episode with projected features -------------------------

# The default episode with projected features, at the default noise (0.1 px,
# the rendered detections' own error, 0.07-0.15 px median). With white
# noise of 0.3 px it stalls 6 deg off: 0.3 px in each image is about 1 cm of
# stereo depth noise on the triangulated markers at 1.5 m.


@pytest.fixture(scope="module")
def projected_episode():
    from push_servo.park.episode import run_park_episode
    from push_servo.scene.scenario import load_scenario

    scenario = load_scenario(
        overrides=["perception.mode=projected"],
        run_key="park.max_time",
    )
    return run_park_episode(scenario=scenario, stream=None).report


def test_the_default_episode_parks_with_projected_features(projected_episode):
    report = projected_episode
    print(
        "projected: {:.1f} mm, {:.2f} deg, {:.1f} s simulated in {:.0f} s "
        "(realtime factor {:.2f})".format(
            1e3 * report["final_position_error_m"],
            report["final_yaw_error_deg"],
            report["sim_time_s"],
            report["wall_time_s"],
            report["realtime_factor"],
        )
    )
    assert report["outcome"] == "parked in the image", report["outcome"]
    assert report["final_position_error_m"] < 0.01
    assert abs(report["final_yaw_error_deg"]) < 2.0
    for kind in ("arm_arm", "arm_table", "arm_box"):
        assert report["contacts"][kind]["samples"] == 0, report["contacts"]
