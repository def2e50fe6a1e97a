"""The world's up in the controller's nominal reconstruction.

The supervisor raises its waypoints over the box (the fingertips pass
``clearance`` above the top) along the world's up. The top plane's
normal is not that direction: the nominal rig's focal lengths and
principal points are off independently in the two cameras, so the
reconstruction is a projective copy of the scene, whose distortion runs
mostly along the viewing rays (the depth). A short vertical way keeps
nearly its direction, while the top face, which spans a range of depths,
comes out tilted. Over 60 wide setups (rig error 5-10 %) the fitted
top plane's normal lies 20.5 deg (median; 44 deg at the 90th
percentile) from the reconstruction of a vertical way at the box, and a
waypoint raised 0.175 m along it stands 6-13 cm beside the point above
the contact (wide seed 1017's right arm was sent 1.0 m out in ABOVE);
on the shipped distribution 10.4 deg (25 deg). The servos' rotation
estimates (P2 eq. 15; at the start the nominal prior) carry each base's
up, known in the cell (the arms stand on the level table), into the
reconstruction: 5.1 deg (12.4 deg) from the vertical way with the
priors alone, averaged over the two arms. The reach test's rotation
(``reach.levelled_bases``) takes the same up. After a move of the head
the estimates are stale until the servos have re-estimated them (P2
eq. 15 over their windows); the top plane is fitted again at once.
"""

from collections.abc import Sequence

import numpy as np

from push_servo.park.reach import ArmBase

Z_UP = np.array([0.0, 0.0, 1.0])


def estimated_up(
    *, bases: Sequence[ArmBase] | None, X_WB: Sequence, fallback
) -> np.ndarray:
    """The unit up (nominal reconstruction, left camera frame): the mean
    over the arms of each base's up (``X_WB``, the cell's layout) through
    its map ``A_ClB`` (the rotation estimate, ``reach.arm_base``); the
    ``fallback`` direction (the top plane's normal) without the bases or
    the layout, or when the mean is not finite. Turned to the
    ``fallback``'s side."""
    fallback = np.asarray(fallback, float)
    if not bases or len(bases) != len(X_WB):
        return fallback
    ups = [
        base.A_ClB @ (X.rotation().inverse() @ Z_UP)
        for base, X in zip(bases, X_WB, strict=True)
    ]
    up = np.mean([u / np.linalg.norm(u) for u in ups], axis=0)
    norm = float(np.linalg.norm(up))
    if not np.isfinite(norm) or norm < 1e-9:
        return fallback
    up /= norm
    return up if up @ fallback >= 0.0 else -up
