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
- with two arms, the way between the two markers, known in the cell
  (forward kinematics and the cell's layout) and seen triangulated,
  corrects that way's shear in the nominal rig's reconstruction
  (``sheared_bases``), and a point's way from the marker is taken back
  into the base frame through the corrected map;
- the rotation itself is taken from the image when the plan is made
  (``levelled_bases``): the world's up in the reconstruction
  (``park.vertical``) and the way between the markers, known in the
  cell;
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
    """An arm's base frame B as the controller sees it from its marker:
    the marker's triangulated point ``p_ClT`` (3,), the marker in the
    base frame by the nominal forward kinematics ``p_BT`` (3,), and
    ``A_ClB`` (3, 3), which maps a way in the base frame to the same way
    in the reconstruction near the marker: the rotation estimate
    ``R_ClB`` (``arm_base``), or that corrected by the other arm's marker
    (``sheared_bases``)."""

    p_ClT: np.ndarray
    p_BT: np.ndarray
    A_ClB: np.ndarray

    @property
    def p_ClB(self) -> np.ndarray:
        """The base's origin in the reconstruction (3,)."""
        return self.p_ClT - self.A_ClB @ self.p_BT


def arm_base(*, p_ClT, R_ClB, p_BT) -> ArmBase:
    """The base from the marker's point ``p_ClT`` (left camera frame),
    the rotation estimate ``R_ClB`` and the marker in the base frame by
    forward kinematics ``p_BT``."""
    return ArmBase(
        p_ClT=np.asarray(p_ClT, float).copy(),
        p_BT=np.asarray(p_BT, float).copy(),
        A_ClB=np.asarray(R_ClB, float).reshape(3, 3).copy(),
    )


MIN_MARKER_SPAN = 0.1
"""The least distance (m, nominal forward kinematics) between the two
markers for ``sheared_bases`` to correct the map along their line."""
MIN_STRETCH = 0.25
"""The least stretch of the map along the markers' line that
``sheared_bases`` takes (the triangulated way's part along the known
way, over that way's length). The corrected map's determinant is the
stretch times the rotation's: near 0 it cannot be inverted, below 0 it
turns the line round. A way that short is a bad triangulation, not the
rig's shear."""


def sheared_bases(*, bases: Sequence[ArmBase], X_WB) -> tuple:
    """Two arms' bases with each map ``A_ClB`` corrected by the other
    arm's marker: the smallest change of ``A_ClB`` that maps the way
    between the two markers in the base frame, ``w`` (nominal forward
    kinematics and the cell's layout ``X_WB``, one pose per arm), onto
    the way between their triangulated points, ``d``:
    ``A + (d - A w) w^T / |w|^2``.

    Why: the nominal rig's focal lengths and principal points are off
    independently in the two cameras, so its reconstruction is not a
    rigid copy of the scene. Far from the head it is sheared: with a 0.14
    m baseline at 2.6 m (wide seed 1003) one marker came out 4 % too
    near and the other 28 % too far, and ``p_ClT - R_ClB p_BT`` put a
    base 0.75 m off. The way between the markers shows the shear along
    the markers' line, which is how the reach's ways from a marker to its
    contacts mostly run. Other than two arms, markers nearer than
    ``MIN_MARKER_SPAN``, a point that is not finite or a stretch along
    the line under ``MIN_STRETCH``: the bases unchanged."""
    if len(bases) != 2:
        return tuple(bases)
    out = []
    for i, j in ((0, 1), (1, 0)):
        X_BiBj = X_WB[i].inverse() @ X_WB[j]
        w = bases[i].p_BT - X_BiBj @ bases[j].p_BT
        d = bases[i].p_ClT - bases[j].p_ClT
        A = bases[i].A_ClB
        ww = float(w @ w)
        if ww < MIN_MARKER_SPAN**2 or not np.all(np.isfinite(d)):
            return tuple(bases)
        if float(w @ np.linalg.solve(A, d)) / ww < MIN_STRETCH:
            return tuple(bases)
        out.append(dc.replace(bases[i], A_ClB=A + np.outer(d - A @ w, w) / ww))
    return tuple(out)


def _frame(a, b) -> np.ndarray:
    """The right-handed orthonormal frame with first axis along ``a`` and
    ``b`` in the plane of the first two (columns)."""
    t1 = a / np.linalg.norm(a)
    t2 = np.cross(t1, b)
    t2 /= np.linalg.norm(t2)
    return np.column_stack([t1, t2, np.cross(t1, t2)])


def levelled_bases(*, bases: Sequence[ArmBase], X_WB, n_Cl) -> tuple:
    """Two arms' bases with each rotation taken from what the image
    shows now rather than from the servo's estimate: the rotation that
    carries the world's up, in the base frame (the cell's layout
    ``X_WB``: the table is level), onto ``n_Cl``, the up in the nominal
    reconstruction (left camera frame; the supervisor gives
    ``vertical.estimated_up``, the top plane's normal before session
    29), and the way between the
    two markers in the base frame (forward kinematics and the layout) as
    near as it can onto their triangulated way (TRIAD, the normal kept
    exactly); then ``sheared_bases``.

    Why: the online estimate ``R_ClB`` (P2 eq. 15) is the rough prior
    until the arm has moved, and stale for a while after the head moves
    (wide seed 1003: a 7 deg head move at 5.8 s and the re-plan refused,
    every contact off by the turn). Both ways are measured in the same
    sheared reconstruction as the points whose reach is asked, so the
    rotation they give is consistent with it: over the table, the reach's
    95th-percentile error is no larger than with the true rotation
    (``tests/park/test_park_reach.py``). Other than two arms with their
    layout: the bases as they are; a normal or a point that is not
    finite, or markers nearer than ``MIN_MARKER_SPAN``: ``sheared_bases``
    of the bases as they are."""
    n_Cl = np.asarray(n_Cl, float)
    if len(bases) != 2 or len(X_WB) != 2:
        return tuple(bases)
    if not np.all(np.isfinite(n_Cl)):
        return sheared_bases(bases=bases, X_WB=X_WB)
    out = []
    for i, j in ((0, 1), (1, 0)):
        X_BiBj = X_WB[i].inverse() @ X_WB[j]
        w = bases[i].p_BT - X_BiBj @ bases[j].p_BT
        d = bases[i].p_ClT - bases[j].p_ClT
        up = X_WB[i].rotation().inverse() @ np.array([0.0, 0.0, 1.0])
        if (
            float(w @ w) < MIN_MARKER_SPAN**2
            or not np.all(np.isfinite(d))
            or np.linalg.norm(np.cross(n_Cl, d)) < 1e-9
        ):
            return sheared_bases(bases=bases, X_WB=X_WB)
        R = _frame(n_Cl, d) @ _frame(up, w).T
        out.append(dc.replace(bases[i], A_ClB=R))
    return sheared_bases(bases=out, X_WB=X_WB)


def horizontal_reach(*, base: ArmBase, p_Cl) -> np.ndarray:
    """(N,) horizontal distances (m) of the points ``p_Cl`` (N, 3) from
    the base's vertical axis (its z axis through its origin), taking
    each point's way from the marker through ``A_ClB``."""
    way = np.atleast_2d(p_Cl) - base.p_ClT
    p_B = base.p_BT + np.linalg.solve(base.A_ClB, way.T).T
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
