"""Sideways slip of a pushed object, measured from two images.

P1's unicycle model assumes the object's reference point moves only along
its motion axis ``y``: no velocity along ``x`` (the nonholonomic
constraint). Two pushers in sticking contact carry the box as a rigid
extension of themselves, so any error of the arms in the direction along
the face moves the box sideways, which the model cannot see: the polar
state then drifts from the rollout and, near the goal, the law has no room
left to turn (``|omega| <= v / r``).

``lateral_displacement`` measures that sideways motion between two frames
from the two top-face homographies, in the object's metric coordinates of
the earlier frame, with no calibration. Summed over the frames of a push
it is the slip that the supervisor's pushers take back
(``ParkConfig.k_slip``).
"""

import numpy as np

from push_servo.pushing.polar_state import apply_homography, normalize


def lateral_displacement(*, H_prev, H_now, y_obj, p_ref=(0.0, 0.0)):
    """The object point ``p_ref``'s displacement along ``x`` (metres).

    Args:
        H_prev, H_now: object -> image homographies (``object_homography``
            of the ordered corners) of the earlier and the later frame.
        y_obj: the motion axis in object coordinates; ``x`` is ``y`` turned
            clockwise, ``(y[1], -y[0])``, as in ``PolarController``.
        p_ref: the object-fixed point of the unicycle model.

    Returns:
        The displacement of ``p_ref`` from the earlier frame to the later
        one, along the earlier frame's ``x`` (object units, m when the
        homographies are metric).
    """
    y_obj = normalize(v=np.asarray(y_obj, float))
    x_obj = np.array([y_obj[1], -y_obj[0]])
    p_ref = np.asarray(p_ref, float)
    # Where p_ref is now, in the earlier frame's object coordinates.
    pixel = apply_homography(H=np.asarray(H_now, float), p=p_ref)
    H_OI_prev = np.linalg.inv(np.asarray(H_prev, float))
    moved = apply_homography(H=H_OI_prev, p=pixel)
    return float((moved - p_ref) @ x_obj)
