"""ProjectedFeatures (perception.mode: projected) against the rendered path.

The same plant states are rendered (the scene diagram of
``BuildSceneDiagram``) and run through the OpenCV detectors, and projected
(a scene without cameras, with a ``ProjectedFeatures`` per camera, noise
off): the projected features must lie within 1 px of the detected ones
where both are valid, and their validity must agree. Then the plain
functions: the projection, the segment-primitive tests, the noise and the
hold.
"""

import dataclasses as dc
from functools import cache

import numpy as np
import pytest
from pydrake.geometry import Box, Capsule, Cylinder, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo

from push_servo.images import rgb_array
from push_servo.perception.box_detection import detect_box_top
from push_servo.perception.fiducials import detect_fiducials
from push_servo.perception.occlusion import (
    bounding_radius,
    primitive_parts,
    segments_hit_box,
    segments_hit_cylinder,
    segments_hit_sphere,
    segments_near_spheres,
)
from push_servo.perception.projected_features import (
    AddProjectedFeatures,
    ProjectedFeatures,
)
from push_servo.perception.projection import (
    frame_noise,
    held,
    marker_reason,
    project_points,
    sphere_view_samples,
    zoomed_K,
)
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
from push_servo.scene.scenario import Scenario
from push_servo.scene.zoom_camera import zoomed_intrinsics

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
# Where the two differ on purpose: a tool over the box's far corner. The
# detector recovers the hidden corner from the two edges' lines; the
# projection, by rule, sees the box only with all four corners in view.
STRICTER = [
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
    for name, box, arms, t in FRAMES + STRICTER:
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


def test_a_hidden_corner_is_stricter_than_the_detector(both_modes):
    for row in both_modes:
        if row["frame"] == "corner hidden":
            assert row["box"].valid, row["where"]
            assert row["projected"].box_reason == "a corner is hidden"
    # Elsewhere on these frames the two still agree.
    for where, feature, detected, projected, error in _pairs(
        both_modes, STRICTER
    ):
        if feature != "box":
            assert detected == projected, (where, feature)
            assert error is None or error < 1.0, (where, feature, error)


# --- the plain functions -------------------------------------------------


def test_projection_is_K_R_t_by_hand():
    rng = np.random.default_rng(1)
    K = np.array([[560.0, 0.0, 319.5], [0.0, 555.0, 239.5], [0.0, 0.0, 1.0]])
    X_WC = RigidTransform(RollPitchYaw(0.3, -2.4, 0.7), [1.3, 0.1, 1.35])
    p_W = X_WC @ np.c_[rng.uniform(-0.5, 0.5, (20, 2)), rng.uniform(1, 2, 20)].T
    p_W = p_W.T
    # P = K [R | t] with [R | t] = X_CW, in homogeneous coordinates.
    P = K @ X_WC.inverse().GetAsMatrix34()
    uvw = (P @ np.c_[p_W, np.ones(20)].T).T
    uv, depth = project_points(K=K, X_WC=X_WC, p_W=p_W)
    np.testing.assert_allclose(uv, uvw[:, :2] / uvw[:, 2:], atol=1e-9)
    np.testing.assert_allclose(depth, uvw[:, 2], atol=1e-12)
    behind = X_WC @ np.array([0.0, 0.0, -1.0])
    uv, depth = project_points(K=K, X_WC=X_WC, p_W=behind[None])
    assert depth[0] < 0 and np.all(np.isnan(uv))


def test_zoomed_K_is_the_zoom_camera_intrinsics():
    info = CameraInfo(640, 480, 560.0, 560.0, 319.5, 239.5)
    for scale in (0.8, 1.15):
        np.testing.assert_allclose(
            zoomed_K(K=info.intrinsic_matrix(), scale=scale),
            zoomed_intrinsics(info=info, scale=scale).intrinsic_matrix(),
        )


def _inside(kind, p, sizes, grow):
    if kind == "sphere":
        return np.linalg.norm(p, axis=-1) < sizes[0] + grow
    if kind == "box":
        return np.all(np.abs(p) < 0.5 * np.asarray(sizes) + grow, axis=-1)
    r, length = sizes
    return (np.hypot(p[..., 0], p[..., 1]) < r + grow) & (
        np.abs(p[..., 2]) < 0.5 * length + grow
    )


@pytest.mark.parametrize(
    "kind, sizes",
    [("sphere", (0.08,)), ("box", (0.4, 0.3, 0.15)), ("cylinder", (0.1, 0.29))],
)
def test_segment_hits_match_a_brute_force_sampling(kind, sizes):
    """Analytic hit == some of 4001 samples along the segment inside; a
    segment that only grazes (the samples disagree between the shape
    shrunk and grown by 0.1 mm) may go either way."""
    rng = np.random.default_rng(7)
    n = 3000
    p0 = rng.uniform(-0.3, 0.3, (n, 3))
    p1 = rng.uniform(-0.3, 0.3, (n, 3))
    if kind == "sphere":
        hit = segments_hit_sphere(p0=p0, p1=p1, radius=sizes[0])
    elif kind == "box":
        hit = segments_hit_box(p0=p0, p1=p1, size=np.array(sizes))
    else:
        hit = segments_hit_cylinder(
            p0=p0, p1=p1, radius=sizes[0], length=sizes[1]
        )
    s = np.linspace(0.0, 1.0, 4001)[None, :, None]
    samples = p0[:, None, :] + s * (p1 - p0)[:, None, :]
    inner = _inside(kind, samples, sizes, -1e-4).any(axis=1)
    outer = _inside(kind, samples, sizes, 1e-4).any(axis=1)
    assert np.all(hit[inner]) and not np.any(hit[~outer])
    assert 0.05 < hit.mean() < 0.95  # Both outcomes are tested.
    # Parallel to an axis, and a segment wholly inside.
    p0 = np.array([[0.0, 0.0, -1.0], [0.5, 0.5, -1.0], [0.0, 0.0, 0.0]])
    p1 = np.array([[0.0, 0.0, 1.0], [0.5, 0.5, 1.0], [0.01, 0.0, 0.01]])
    if kind == "sphere":
        hit = segments_hit_sphere(p0=p0, p1=p1, radius=sizes[0])
    elif kind == "box":
        hit = segments_hit_box(p0=p0, p1=p1, size=np.array(sizes))
    else:
        hit = segments_hit_cylinder(
            p0=p0, p1=p1, radius=sizes[0], length=sizes[1]
        )
    assert hit.tolist() == [True, False, True]


def test_broad_phase_keeps_every_hit():
    """A segment that hits a part comes within its bounding radius."""
    rng = np.random.default_rng(3)
    p0 = rng.uniform(-0.4, 0.4, (2000, 3))
    end = np.array([0.9, 0.1, 1.2])  # The camera: the segments' common end.
    for shape in (Box(0.4, 0.3, 0.15), Cylinder(0.1, 0.29), Sphere(0.08)):
        (part,) = primitive_parts(shape)
        near = segments_near_spheres(
            p0=p0,
            p1=end,
            centres=np.zeros((1, 3)),
            radii=np.array([bounding_radius(part)]),
        )[:, 0]
        sizes = np.array(part.sizes)
        if part.kind == "box":
            hit = segments_hit_box(p0=p0, p1=end[None], size=sizes)
        elif part.kind == "cylinder":
            hit = segments_hit_cylinder(
                p0=p0, p1=end[None], radius=sizes[0], length=sizes[1]
            )
        else:
            hit = segments_hit_sphere(p0=p0, p1=end[None], radius=sizes[0])
        assert hit.any() and not np.any(hit & ~near), part.kind
        assert near.mean() < 0.9  # It culls.


def test_shapes_become_parts():
    assert primitive_parts(Sphere(0.1))[0].kind == "sphere"
    assert primitive_parts(Box(1, 2, 3))[0].sizes == (1, 2, 3)
    assert primitive_parts(Cylinder(0.1, 0.2))[0].sizes == (0.1, 0.2)
    capsule = primitive_parts(Capsule(0.1, 0.4))
    assert [p.kind for p in capsule] == ["cylinder", "sphere", "sphere"]
    assert [p.p_GP[2] for p in capsule] == [0.0, -0.2, 0.2]


def test_sphere_outline_touches_the_viewing_rays():
    camera = np.array([1.3, 0.0, 1.35])
    centre = np.array([0.5, 0.2, 0.15])
    rim, interior, _ = sphere_view_samples(
        centre_W=centre, radius=0.025, camera_W=camera
    )
    np.testing.assert_allclose(np.linalg.norm(rim - centre, axis=1), 0.025)
    # Tangent: the ray to each rim point is normal to the radius there.
    rays = rim - camera
    radial = rim - centre
    np.testing.assert_allclose(
        np.einsum("ij,ij->i", rays, radial), 0, atol=1e-12
    )
    # The interior samples lie on the half facing the camera.
    np.testing.assert_allclose(np.linalg.norm(interior - centre, axis=1), 0.025)
    assert np.all((interior - centre) @ (camera - centre) > 0)


def test_marker_rules_mirror_the_detector():
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    rim = np.c_[300 + 9 * np.cos(angles), 200 + 9 * np.sin(angles)]
    kwargs = dict(
        centre_uv=np.array([300.0, 200.0]),
        centre_depth=1.5,
        rim_uv=rim,
        image_size=(640, 480),
    )
    seen = np.ones(24, bool)
    assert (
        marker_reason(
            rim_visible=seen, interior_visible=np.ones(36, bool), **kwargs
        )
        == ""
    )
    # A rod over a wedge: still seen. All but a sliver of the outline: not.
    wedge = seen.copy()
    wedge[:4] = False
    assert (
        marker_reason(
            rim_visible=wedge, interior_visible=np.ones(36, bool), **kwargs
        )
        == ""
    )
    sliver = np.zeros(24, bool)
    sliver[:6] = True
    assert "outline" in marker_reason(
        rim_visible=sliver, interior_visible=np.ones(36, bool), **kwargs
    )
    little = np.zeros(36, bool)
    little[:10] = True
    assert "too little of the marker" in marker_reason(
        rim_visible=seen, interior_visible=little, **kwargs
    )
    edge = dict(kwargs, rim_uv=rim - [295.0, 0.0])
    assert "border" in marker_reason(
        rim_visible=seen, interior_visible=np.ones(36, bool), **edge
    )


def test_noise_statistics_and_determinism():
    std = 0.3
    draws = np.concatenate(
        [
            frame_noise(seed=3, stream=0, frame=k, std=std, size=20)
            for k in range(2000)
        ]
    )
    n = len(draws)
    assert abs(draws.mean()) < 4 * std / np.sqrt(n)
    assert abs(draws.std() / std - 1.0) < 0.03
    again = frame_noise(seed=3, stream=0, frame=17, std=std, size=20)
    np.testing.assert_array_equal(again, draws[17 * 20 : 18 * 20])
    other = frame_noise(seed=3, stream=1, frame=17, std=std, size=20)
    assert abs(np.corrcoef(again, other)[0, 1]) < 0.8
    assert not np.any(frame_noise(seed=3, stream=0, frame=1, std=0, size=4))


def test_held_keeps_the_last_valid_value():
    last, new = np.array([1.0, 2.0]), np.array([np.nan, np.nan])
    np.testing.assert_array_equal(held(last=last, new=new, valid=False), last)
    np.testing.assert_array_equal(
        held(last=last, new=[3.0, 4.0], valid=True), [3.0, 4.0]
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
