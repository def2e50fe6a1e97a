"""The window helpers of push_servo.perception.roi, and the claims its
docstrings make about morphology on parts of a mask, on random masks."""

import cv2
import numpy as np

from push_servo.perception import roi
from push_servo.perception.box_detection import BoxDetectionParams
from push_servo.perception.box_region import morphology_radius

SIZE = (640, 480)


def random_blobs(rng, *, shape=(120, 160), n=12):
    mask = np.zeros(shape, np.uint8)
    for _ in range(n):
        centre = (
            int(rng.integers(0, shape[1])),
            int(rng.integers(0, shape[0])),
        )
        axes = (int(rng.integers(1, 14)), int(rng.integers(1, 14)))
        cv2.ellipse(
            mask, centre, axes, float(rng.uniform(0, 180)), 0, 360, 255, -1
        )
    # Specks and seams.
    mask[rng.random(shape) < 0.01] = 255
    mask[rng.random(shape) < 0.02] = 0
    return mask


def clean(mask):
    p = BoxDetectionParams()
    mask = cv2.morphologyEx(
        mask, cv2.MORPH_CLOSE, np.ones((p.close_px, p.close_px), np.uint8)
    )
    return cv2.morphologyEx(
        mask, cv2.MORPH_OPEN, np.ones((p.open_px, p.open_px), np.uint8)
    )


def test_morphology_on_parts_and_windows():
    # The two claims of roi's docstrings on random masks: on the part
    # around the nonzero pixels (pad 2 R) the clean-up is the same; in a
    # window it is the same wherever R or more from an inner edge (on
    # these masks it differs at R - 2 from the edges).
    radius = morphology_radius(params=BoxDetectionParams())
    assert radius == 6
    rng = np.random.default_rng(0)
    for _ in range(40):
        mask = np.zeros((200, 260), np.uint8)
        mask[40:160, 50:210] = random_blobs(rng)
        whole = clean(mask)
        part = roi.nonzero_window(mask=mask, pad=2 * radius)
        on_part = np.zeros_like(mask)
        x0, y0, x1, y1 = part
        on_part[y0:y1, x0:x1] = clean(roi.crop(image=mask, window=part))
        np.testing.assert_array_equal(on_part, whole)
        # Blobs everywhere, a window anywhere.
        mask = random_blobs(rng, shape=(200, 260), n=60)
        whole = clean(mask)
        w = (
            int(rng.integers(0, 80)),
            int(rng.integers(0, 60)),
            int(rng.integers(180, 261)),
            int(rng.integers(140, 201)),
        )
        in_window = clean(roi.crop(image=mask, window=w))
        inner = (
            slice(radius if w[1] > 0 else 0, None if w[3] == 200 else -radius),
            slice(radius if w[0] > 0 else 0, None if w[2] == 260 else -radius),
        )
        np.testing.assert_array_equal(
            in_window[inner], roi.crop(image=whole, window=w)[inner]
        )
    assert roi.nonzero_window(mask=np.zeros((5, 5), np.uint8), pad=2) is None


def test_window_helpers():
    assert roi.grow(bounds=roi.EMPTY_BOUNDS, margin=5, image_size=SIZE) is None
    assert roi.grow(bounds=[np.nan] * 4, margin=5, image_size=SIZE) is None
    grown = roi.grow(bounds=[10, 20, 30, 40], margin=15, image_size=SIZE)
    assert grown == (0, 5, 45, 55)
    grown = roi.grow(bounds=[600, 400, 630, 470], margin=20, image_size=SIZE)
    assert grown == (580, 380, 640, 480)
    window = (100, 100, 200, 200)
    # Inner edges need the band; edges on the image border do not.
    assert roi.clear_of_edges(
        boxes=[[3, 3, 97, 97]], window=window, image_size=SIZE, band=3
    )
    assert not roi.clear_of_edges(
        boxes=[[2, 3, 97, 97]], window=window, image_size=SIZE, band=3
    )
    assert not roi.clear_of_edges(
        boxes=[[3, 3, 98, 97]], window=window, image_size=SIZE, band=3
    )
    assert roi.clear_of_edges(
        boxes=[[0, 0, 40, 40]], window=(0, 0, 50, 50), image_size=SIZE, band=3
    )
    assert roi.clear_of_edges(
        boxes=[[10, 10, 40, 40]],
        window=(600, 440, 640, 480),
        image_size=SIZE,
        band=3,
    )
    assert not roi.clear_of_edges(
        boxes=[[1, 10, 40, 40]],
        window=(600, 440, 640, 480),
        image_size=SIZE,
        band=3,
    )
