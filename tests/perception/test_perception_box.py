"""Accuracy of detect_box_top: synthetic images (exact truth, OpenCV pixel
convention) and images rendered by the scene against the projection of the
true corners (true camera, true box pose; test-side only)."""

import cv2
import numpy as np
import pytest
from perception_test_helpers import (
    RENDER_OFFSET_PX,
    box_poses,
    corner_errors,
    make_rig,
)

from push_servo.perception.box_detection import (
    BoxDetectionParams,
    detect_box_top,
    quad_centroid,
    signed_area,
)

YELLOW = (222, 189, 0)
MAGENTA = (222, 0, 222)
TABLE = (122, 111, 100)


def draw_top(*, corners, patch, size=(360, 480), supersample=8):
    """An anti-aliased image of a top face with exact sub-pixel corners:
    drawn 8x larger, then area-averaged. Pixel centres are at integers."""
    h, w = size
    big = np.zeros((h * supersample, w * supersample, 3), np.uint8)
    big[:] = TABLE

    def fixed(p):  # low-res pixel -> high-res fixed point (4 fraction bits)
        return np.round(((np.asarray(p) + 0.5) * supersample - 0.5) * 16)

    for poly, colour in ((corners, YELLOW), (patch, MAGENTA)):
        cv2.fillPoly(big, [fixed(poly).astype(np.int32)], colour, shift=4)
    return cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)


def synthetic_top(*, rng):
    """Corners and patch of a 200 x 150 px face seen from straight above
    (v = -y, so counter-clockwise from above is counter-clockwise on the
    screen), turned by a random angle, with a mild perspective warp."""
    half = np.array([100.0, 75.0])
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    # The patch square of box.sdf, scaled to the face: centre (0.145,
    # 0.095) m of (0.2, 0.15) m half sizes, side 0.07 m.
    pc = np.array([0.145 / 0.2, 0.095 / 0.15]) * half
    ps = 0.035 / 0.2 * half[0]
    patch = pc + np.array([[-ps, -ps], [ps, -ps], [ps, ps], [-ps, ps]])
    angle = rng.uniform(-np.pi, np.pi)
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    H = np.eye(3)
    H[2, :2] = rng.uniform(-4e-4, 4e-4, 2)
    centre = np.array([240.0, 180.0]) + rng.uniform(-30, 30, 2)

    def to_image(p):
        q = (p @ R.T) * [1, -1]
        q = np.c_[q, np.ones(len(q))] @ H.T
        return q[:, :2] / q[:, 2:] + centre

    return to_image(signs * half), to_image(patch), to_image(np.zeros((1, 2)))


def test_synthetic_corners_are_unbiased_and_ordered():
    rng = np.random.default_rng(7)
    errors, centre_errors = [], []
    for _ in range(8):
        corners, patch, centre = synthetic_top(rng=rng)
        detection = detect_box_top(rgb=draw_top(corners=corners, patch=patch))
        assert detection.valid, detection.reason
        errors.append(detection.corners - corners)
        centre_errors.append(np.linalg.norm(detection.centroid - centre[0]))
    errors = np.array(errors)
    distances = np.linalg.norm(errors, axis=2)
    assert distances.max() < 0.3, "order wrong or corners off"
    assert np.median(distances) < 0.15
    assert np.all(np.abs(errors.reshape(-1, 2).mean(axis=0)) < 0.03), "bias"
    assert max(centre_errors) < 0.2


def test_order_counter_clockwise_on_screen_and_mirror_rejected():
    # Seen from above, the object's counter-clockwise order is counter-
    # clockwise on the screen (negative shoelace in u, v). A mirror image
    # (a face seen from below) puts the patch off its square in face
    # coordinates (s and t swap), so it is not taken for the box.
    rng = np.random.default_rng(3)
    corners, patch, _ = synthetic_top(rng=rng)
    mirror = np.array([480.0 - 1.0, 0.0])
    flip = np.array([-1.0, 1.0])
    corners_m, patch_m = mirror + corners * flip, mirror + patch * flip
    detection = detect_box_top(rgb=draw_top(corners=corners_m, patch=patch_m))
    assert not detection.valid
    assert detection.reason == "patch not where it belongs on the face"
    detection = detect_box_top(rgb=draw_top(corners=corners, patch=patch))
    assert signed_area(polygon=detection.corners) < 0
    assert np.allclose(detection.corners, corners, atol=0.3)


def test_centroid_is_the_diagonal_intersection():
    corners = np.array([[10.0, 0.0], [0.0, 0.0], [0.0, 10.0], [12.0, 14.0]])
    c = quad_centroid(corners=corners)
    for a, b in ((0, 2), (1, 3)):
        d = corners[b] - corners[a]
        e = c - corners[a]
        assert abs(d[0] * e[1] - d[1] * e[0]) < 1e-9


HEADS = ("default", "side")
NUM_POSES = 12


@pytest.fixture(scope="module")
def rendered_detections():
    """Per head: a list of (pose, camera, detection, true corners, true
    centre, true centre without the render offset)."""
    out = {}
    for head in HEADS:
        rig = make_rig(head=head)
        rows = []
        for pose in box_poses(n=NUM_POSES, seed=11):
            X_WB = rig.set_box(xy_yaw=pose)
            for camera in ("left", "right"):
                detection = detect_box_top(rgb=rig.render_rgb(camera=camera))
                rows.append(
                    (
                        pose,
                        camera,
                        detection,
                        rig.true_corners(X_WB=X_WB, camera=camera),
                        rig.true_centre(X_WB=X_WB, camera=camera),
                    )
                )
        out[head] = rows
    return out


def test_poses_exercise_the_order_logic():
    poses = box_poses(n=NUM_POSES, seed=11)
    # Yaws all around: no gap of 60 degrees or more.
    yaws = np.sort(np.mod([p[2] for p in poses], 360.0))
    assert np.diff(np.r_[yaws, yaws[0] + 360.0]).max() < 60.0
    xs, ys = np.array([p[0] for p in poses]), np.array([p[1] for p in poses])
    assert xs.min() < 0.45 and xs.max() > 0.65
    assert ys.min() < -0.1 and ys.max() > 0.1


@pytest.mark.parametrize("head", HEADS)
def test_rendered_corners_accurate_and_ordered(rendered_detections, head):
    errors = []
    for pose, camera, detection, truth, _ in rendered_detections[head]:
        assert detection.valid, f"{pose} {camera}: {detection.reason}"
        e = corner_errors(detected=detection.corners, truth=truth)
        # The order: every corner is nearest its own true corner.
        d = np.linalg.norm(
            detection.corners[:, None, :] - truth[None, :, :], axis=2
        )
        assert np.all(np.argmin(d, axis=1) == np.arange(4)), f"{pose} order"
        errors.append(e)
    errors = np.concatenate(errors)
    assert np.median(errors) <= 0.5, f"median {np.median(errors):.3f} px"
    assert errors.max() <= 1.0, f"max {errors.max():.3f} px"


@pytest.mark.parametrize("head", HEADS)
def test_rendered_centroid_accurate(rendered_detections, head):
    errors = [
        np.linalg.norm(detection.centroid - centre)
        for _, _, detection, _, centre in rendered_detections[head]
    ]
    assert np.median(errors) <= 0.25, f"median {np.median(errors):.3f} px"
    assert max(errors) <= 0.6, f"max {max(errors):.3f} px"


def test_render_half_pixel_offset(rendered_detections):
    # The renderer draws half a pixel up-left of Drake's CameraInfo model
    # (the synthetic test shows the detector itself is unbiased); the
    # truth of these tests includes that offset. If this fails, Drake or
    # VTK changed and RENDER_OFFSET_PX must follow.
    offsets = [
        detection.centroid - (centre - RENDER_OFFSET_PX)
        for rows in rendered_detections.values()
        for _, _, detection, _, centre in rows
    ]
    mean = np.mean(offsets, axis=0)
    assert np.allclose(mean, RENDER_OFFSET_PX, atol=0.12), mean


def test_no_top_gives_invalid_nan():
    rgb = np.full((360, 480, 3), TABLE, np.uint8)
    detection = detect_box_top(rgb=rgb)
    assert not detection.valid
    assert np.all(np.isnan(detection.corners))
    assert np.all(np.isnan(detection.centroid))
    assert detection.reason


def test_params_are_used():
    # A hue band that excludes the yellow finds nothing.
    rng = np.random.default_rng(1)
    corners, patch, _ = synthetic_top(rng=rng)
    rgb = draw_top(corners=corners, patch=patch)
    params = BoxDetectionParams(top_hue=(90, 100))
    assert detect_box_top(rgb=rgb).valid
    assert not detect_box_top(rgb=rgb, params=params).valid
