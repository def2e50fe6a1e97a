"""The plain functions of the projected features: the projection against
K [R | t], the segment-primitive tests against a brute-force sampling, the
sphere's outline, the marker rules, the noise and the hold."""

import numpy as np
import pytest
from pydrake.geometry import Box, Capsule, Cylinder, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.sensors import CameraInfo

from push_servo.perception.occlusion import (
    bounding_radius,
    primitive_parts,
    segments_hit_box,
    segments_hit_cylinder,
    segments_hit_sphere,
    segments_near_spheres,
)
from push_servo.perception.projection import (
    frame_noise,
    held,
    marker_reason,
    project_points,
    sphere_view_samples,
    zoomed_K,
)
from push_servo.scene.zoom_camera import zoomed_intrinsics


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
