"""A running mean of image points over the frames they have stood still.

Used where a few noisy detections fix a geometric fit exactly: the box
top's corners for its plane (``park.still_box``) and the fiducials for the
target transfer (``perception.fiducials``). The points' pixel noise falls
by sqrt(n) over n frames; a point that moves more than ``STILL_PX`` from
its mean (the box pushed, the camera zoomed or moved) starts the mean
again at once, so it never lags a real change.
"""

import numpy as np

STILL_PX = 2.0
"""A point farther than this (px) from its mean: it moved (0.3 px of
noise in each of two frames puts a point 2 px off once in 65 000)."""
MAX_FRAMES = 25
"""The mean's length (frames; 1 s at 25 Hz); a running mean after it."""


def still_mean(*, current, mean, count) -> tuple[np.ndarray, int]:
    """``(mean, count)`` after the frame's points ``current`` (n, 2): added
    to ``mean`` (of ``count`` frames), or ``current`` alone when a point
    moved more than ``STILL_PX`` or there is no mean (``count`` 0)."""
    current = np.asarray(current, float)
    if count > 0 and np.all(
        np.linalg.norm(current - np.asarray(mean, float), axis=1) <= STILL_PX
    ):
        k = min(count, MAX_FRAMES - 1)
        return (k * mean + current) / (k + 1), min(count + 1, MAX_FRAMES)
    return current.copy(), 1
