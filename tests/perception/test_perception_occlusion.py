"""detect_box_top with part of the top hidden: grey occluders painted over
rendered images (an arm or a tool in front of the box).

The fractions asserted here are the measured ones (see the module
docstring of push_servo.perception.box_detection), a little rounded down:

* a disc over any corner but the patch corner: 25 % of the top;
* a straight cut across a corner (perpendicular to the diagonal): 10 %;
* a notch from the middle of an edge, 60 % of the edge wide: 50 %;
* tool-like bars (8 to 40 px wide, 1 to 3 of them): 10 %.

Hidden fraction = hidden top pixels / top pixels (the true quad).
"""

import cv2
import numpy as np
import pytest
from perception_test_helpers import corner_errors, make_rig

from push_servo.perception.box_detection import detect_box_top

GREY = (90, 90, 95)
POSES = [[0.55, 0.0, -20.0], [0.45, 0.1, 60.0], [0.65, -0.1, 130.0]]

DISC_FRACTION = 0.25
CUT_FRACTION = 0.10
NOTCH_FRACTION = 0.50
BAR_FRACTION = 0.10


@pytest.fixture(scope="module")
def scenes():
    """(rgb, true corners) per pose, default head, left camera."""
    rig = make_rig(head="default")
    out = []
    for pose in POSES:
        X_WB = rig.set_box(xy_yaw=pose)
        out.append((rig.render_rgb(), rig.true_corners(X_WB=X_WB)))
    return out


def quad_mask(corners, shape):
    mask = np.zeros(shape[:2], np.uint8)
    cv2.fillConvexPoly(
        mask, np.round(corners * 16).astype(np.int32), 1, cv2.LINE_8, 4
    )
    return mask.astype(bool)


def hidden_fraction(occluder, corners):
    top = quad_mask(corners, occluder.shape)
    return (top & occluder).sum() / top.sum()


def grid(shape):
    v, u = np.mgrid[: shape[0], : shape[1]]
    return u, v


def sized(make, corners, shape, fraction):
    """The occluder of a one-parameter family make(size in [0, 1]) that
    hides ``fraction`` of the top (bisection on the size)."""
    lo, hi = 0.0, 1.0
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        if hidden_fraction(make(mid), corners) < fraction:
            lo = mid
        else:
            hi = mid
    occluder = make(hi)
    assert hidden_fraction(occluder, corners) >= fraction - 0.01
    return occluder


def patch_mask(corners, shape):
    """The patch square of box.sdf in the image, through the homography
    of the true corners (face coordinates s in [0.775, 0.95], t in
    [0.70, 0.933])."""
    H = cv2.getPerspectiveTransform(
        np.float32([[1, 1], [0, 1], [0, 0], [1, 0]]),
        corners.astype(np.float32),
    )
    (s0, s1), (t0, t1) = (0.775, 0.95), (0.70, 0.9333)
    st = np.array([[s0, t0], [s1, t0], [s1, t1], [s0, t1]])
    q = np.c_[st, np.ones(4)] @ H.T
    return quad_mask(q[:, :2] / q[:, 2:], shape)


def disc_at(corners, k, shape):
    u, v = grid(shape)
    diagonal = np.linalg.norm(corners[0] - corners[2])
    c = corners[k]
    return lambda size: (
        (u - c[0]) ** 2 + (v - c[1]) ** 2 <= (size * diagonal) ** 2
    )


def cut_at(corners, k, shape):
    u, v = grid(shape)
    centre = corners.mean(axis=0)
    d = (corners[k] - centre) / np.linalg.norm(corners[k] - centre)
    reach = (corners[k] - centre) @ d
    along = (u - centre[0]) * d[0] + (v - centre[1]) * d[1]
    return lambda size: along >= reach * (1 - size)


def notch_at(corners, a, b, shape):
    u, v = grid(shape)
    centre = corners.mean(axis=0)
    mid = 0.5 * (corners[a] + corners[b])
    t = corners[b] - corners[a]
    length = np.linalg.norm(t)
    t /= length
    n = (centre - mid) / np.linalg.norm(centre - mid)
    s = (u - mid[0]) * t[0] + (v - mid[1]) * t[1]
    q = (u - mid[0]) * n[0] + (v - mid[1]) * n[1]
    depth = 2 * np.linalg.norm(centre - mid)
    return lambda size: (
        (np.abs(s) <= 0.3 * length) & (q >= -20) & (q <= size * depth)
    )


def check(rgb, corners, occluder):
    image = rgb.copy()
    image[occluder] = GREY
    detection = detect_box_top(rgb=image)
    assert detection.valid, detection.reason
    errors = corner_errors(detected=detection.corners, truth=corners)
    assert np.median(errors) < 1.0, errors
    return detection


@pytest.mark.parametrize("k", [1, 2, 3])
def test_disc_over_a_corner(scenes, k):
    for rgb, corners in scenes:
        occ = sized(
            disc_at(corners, k, rgb.shape), corners, rgb.shape, DISC_FRACTION
        )
        check(rgb, corners, occ)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_straight_cut_across_a_corner(scenes, k):
    for rgb, corners in scenes:
        occ = sized(
            cut_at(corners, k, rgb.shape), corners, rgb.shape, CUT_FRACTION
        )
        check(rgb, corners, occ)


@pytest.mark.parametrize("edge", [(1, 2), (2, 3), (3, 0)])
def test_notch_from_an_edge(scenes, edge):
    for rgb, corners in scenes:
        occ = sized(
            notch_at(corners, *edge, rgb.shape),
            corners,
            rgb.shape,
            NOTCH_FRACTION,
        )
        check(rgb, corners, occ)


def test_tool_like_bars(scenes):
    rng = np.random.default_rng(4)
    tried = 0
    for rgb, corners in scenes:
        done = 0
        while done < 6:
            occ = np.zeros(rgb.shape[:2], np.uint8)
            for _ in range(rng.integers(1, 4)):
                width = int(rng.choice([8, 20, 40]))
                s, t = rng.uniform(0.1, 0.9, 2)
                p = (
                    (1 - s) * (1 - t) * corners[2]
                    + s * (1 - t) * corners[3]
                    + s * t * corners[0]
                    + (1 - s) * t * corners[1]
                )
                angle = rng.uniform(0, np.pi)
                d = np.array([np.cos(angle), np.sin(angle)])
                end = p + d * 1000 if rng.random() < 0.5 else p
                a, b = np.round(p - d * 1000), np.round(end)
                cv2.line(occ, a.astype(int), b.astype(int), 1, width)
            occ = occ.astype(bool)
            tried += 1
            if hidden_fraction(occ, corners) > BAR_FRACTION:
                continue
            patch = patch_mask(corners, rgb.shape)
            if (patch & occ).sum() > 0.5 * patch.sum():
                continue  # The patch is needed (see test_hidden_patch...).
            check(rgb, corners, occ)
            done += 1
    assert tried < 200


def test_hidden_patch_is_invalid(scenes):
    for rgb, corners in scenes:
        patch = patch_mask(corners, rgb.shape).astype(np.uint8)
        occ = cv2.dilate(patch, np.ones((7, 7), np.uint8)).astype(bool)
        assert hidden_fraction(occ, corners) < 0.1
        image = rgb.copy()
        image[occ] = GREY
        detection = detect_box_top(rgb=image)
        assert not detection.valid
        assert detection.reason == "patch not seen"
        assert np.all(np.isnan(detection.corners))


def test_hidden_top_is_invalid(scenes):
    for rgb, corners in scenes:
        centre = corners.mean(axis=0)
        grown = centre + 1.1 * (corners - centre)
        occ = quad_mask(grown, rgb.shape)
        image = rgb.copy()
        image[occ] = GREY
        detection = detect_box_top(rgb=image)
        assert not detection.valid
        assert np.all(np.isnan(detection.centroid))


def test_hidden_patch_corner_is_invalid(scenes):
    for rgb, corners in scenes:
        occ = sized(disc_at(corners, 0, rgb.shape), corners, rgb.shape, 0.15)
        image = rgb.copy()
        image[occ] = GREY
        assert not detect_box_top(rgb=image).valid
