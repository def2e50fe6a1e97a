"""Which pushing points the two arms can take, as the image shows.

- ``arms_side_predicate``: the planner's ``reachable`` predicate for P1's
  push direction (``pushing.push_direction``): the pushed face looks
  towards the arms, the points are shared without one arm reaching across
  to the other's side, and (with a reach test, ``park.reach``) each arm
  reaches the point it takes.
- ``assign_pushers``: each pushing point to the arm whose marker is
  nearer in the image.
"""

import math
from collections.abc import Callable

import numpy as np

from push_servo.pushing.polar_state import object_frame_in_image
from push_servo.pushing.pushing_points import object_to_image

WithinReach = Callable[[int, np.ndarray], bool]
"""``within_reach(arm, uv)``: whether arm ``arm`` reaches all the left-image
pixels ``uv`` (N, 2) at push height (``park.reach.reach_test``)."""


def arms_side_predicate(
    *,
    H_IO: np.ndarray,
    p_arms: np.ndarray,
    cone_deg: float,
    max_cross: float | None = None,
    within_reach: WithinReach | None = None,
):
    """A ``reachable(y_obj, p_left, p_right)`` predicate: the pushed face
    (outward normal -y) looks towards the arms' markers in the image.

    With ``max_cross``, the pushing points must also be shared between the
    arms without one reaching across to the other's side: along the image
    line from one marker to the other (at -1/2 and +1/2, the midpoint at
    0), the outer point of each side lies at most ``max_cross`` beyond the
    midpoint. Two points both far on one arm's side send the other arm
    across it (the arms collide).

    With ``within_reach``, each arm must also reach the pushing point it
    takes (``assign_pushers``).
    """
    G = object_to_image(H_IO=H_IO, p=np.zeros(2))
    towards = np.mean(p_arms, axis=0) - G
    towards /= np.linalg.norm(towards)
    cos_cone = math.cos(math.radians(cone_deg))
    mid = np.mean(p_arms, axis=0)
    axis = np.asarray(p_arms[0], float) - p_arms[1]

    def reachable(*, y_obj, p_left=None, p_right=None, **_):
        _, y_img = object_frame_in_image(H_IO=H_IO, y_obj=np.asarray(y_obj))
        if float(-y_img @ towards) < cos_cone:
            return False
        if max_cross is None or p_left is None or p_right is None:
            return True
        uv = object_to_image(H_IO=H_IO, p=np.stack([p_left, p_right]))
        s = (uv - mid) @ axis / float(axis @ axis)
        return bool(s.max() >= -max_cross and s.min() <= max_cross)

    def reachable_by_both(*, y_obj, p_left=None, p_right=None, **_):
        if not reachable(y_obj=y_obj, p_left=p_left, p_right=p_right):
            return False
        if within_reach is None or p_left is None or p_right is None:
            return True
        p_obj = np.stack([p_left, p_right])
        pushers = assign_pushers(H_IO=H_IO, p_obj=p_obj, p_arms=p_arms)
        return all(
            within_reach(arm, object_to_image(H_IO=H_IO, p=p_obj[k]))
            for arm, k in enumerate(pushers)
        )

    return reachable_by_both


def assign_pushers(*, H_IO, p_obj, p_arms) -> tuple[int, int]:
    """Each pushing point to the nearer arm's marker (image): the pushing
    point index of each arm."""
    p_img = object_to_image(H_IO=H_IO, p=p_obj)
    straight = np.linalg.norm(p_img[0] - p_arms[0]) + np.linalg.norm(
        p_img[1] - p_arms[1]
    )
    crossed = np.linalg.norm(p_img[1] - p_arms[0]) + np.linalg.norm(
        p_img[0] - p_arms[1]
    )
    return (0, 1) if straight <= crossed else (1, 0)
