"""How far out an arm is asked to push, as the controller can tell.

The planner (``park.planner``) works in the image and knows nothing of
where the arms stand, so it could ask an arm to push a point it cannot
reach: a couple's contact on the far side face of a box far out, or a
pushing point that the push carries to a goal beyond the arm's reach
(wide seed 1011: the right fingertip asked 0.95 m out, the arm stretched
with its tool tilted and its upper arm low, the other arm's forearm came
down on it). This module gives the planner a reach test without
calibration, from what each arm's servo has (P2 sec. II-III):

- the marker's triangulated point ``p_ClT`` (nominal rig, left camera
  frame), the nominal arm's forward kinematics ``p_BT(q)`` (the marker in
  the arm's base frame, from its own joint states) and the online
  estimate ``R_ClB`` of the base's orientation (P2 eq. 15) give the base's
  origin ``p_ClB = p_ClT - R_ClB p_BT`` (``arm_base``);
- a point ``p_Cl`` is then ``|[R_ClB^T (p_Cl - p_ClB)]_xy|`` from the
  base's vertical axis (``horizontal_reach``). Since ``p_Cl - p_ClB =
  (p_Cl - p_ClT) + R_ClB p_BT``, the rig's scale error and the rotation
  error enter through the way from the marker to the point only, not
  through the whole arm;
- ``reach_test`` lifts left-image pixels onto the box's top plane and
  raises them to the markers' push height (``top_plane.point_above``, as
  the waypoints are made) and asks that each be within ``MAX_REACH`` of
  the arm's base.
"""

import dataclasses as dc
from collections.abc import Callable, Sequence

import numpy as np

from push_servo.park.top_plane import Plane, point_above
from push_servo.stereo.rig import StereoRig

MAX_REACH = 0.88
"""The farthest a marker is asked to push from its arm's base axis,
horizontally (m): where the nominal arm's tool-down inverse kinematics
stops solving (0.81-0.82 m at fingertip heights 0.025-0.125 m and every
bearing) and 0.06 m for the estimate's error. That error is the rotation
estimate's, over the way from the marker to the point: before the arms
have moved it is the prior's (10 deg in the shipped scenario), and the
shipped goal's pushing points, 0.78 m out (``fair_setup.REACH``), lie
0.3 m from the home markers: 0.3 sin(10 deg) = 0.05 m. What it keeps
out: wide seed 1011's 0.95 m, and a couple whose far contact the turn
sweeps to 0.9-1.05 m."""


@dc.dataclass(frozen=True)
class ArmBase:
    """An arm's base frame B in the left camera frame, as estimated:
    its origin ``p_ClB`` (3,) and orientation ``R_ClB`` (3, 3)."""

    p_ClB: np.ndarray
    R_ClB: np.ndarray


def arm_base(*, p_ClT, R_ClB, p_BT) -> ArmBase:
    """The base from the marker's point ``p_ClT`` (left camera frame),
    the rotation estimate ``R_ClB`` and the marker in the base frame by
    forward kinematics ``p_BT``."""
    R = np.asarray(R_ClB, float).reshape(3, 3)
    p_ClB = np.asarray(p_ClT, float) - R @ np.asarray(p_BT, float)
    return ArmBase(p_ClB=p_ClB, R_ClB=R)


def horizontal_reach(*, base: ArmBase, p_Cl) -> np.ndarray:
    """(N,) horizontal distances (m) of the points ``p_Cl`` (N, 3) from
    the base's vertical axis (its z axis through its origin)."""
    p_B = (np.atleast_2d(p_Cl) - base.p_ClB) @ base.R_ClB
    return np.hypot(p_B[:, 0], p_B[:, 1])


def reach_test(
    *,
    bases: Sequence[ArmBase],
    rig: StereoRig,
    plane: Plane,
    height: float,
    max_reach: float = MAX_REACH,
) -> Callable[[int, np.ndarray], bool]:
    """``within_reach(arm, uv)``: whether arm ``arm`` (index into
    ``bases``) reaches every left-image pixel of ``uv`` (N, 2) lifted onto
    ``plane`` and raised by ``height`` (the markers' push height)."""

    def within_reach(arm: int, uv) -> bool:
        uv = np.atleast_2d(np.asarray(uv, float))
        try:
            p_Cl = np.array(
                [
                    point_above(rig=rig, plane=plane, uv=p, height=height)
                    for p in uv
                ]
            )
        except ValueError:  # A ray parallel to the top: no point.
            return False
        reach = horizontal_reach(base=bases[arm], p_Cl=p_Cl)
        return bool(np.all(reach <= max_reach))

    return within_reach
