"""``BoxContactTracker``: the box top through short occlusions in contact.

When the camera sees the box from above the arms, a pusher's tool or an
arm link often hides a corner while it turns or pushes the box (the
patch's corner, which the detector needs to order the corners, or two
corners at once). The features are then lost and the arms hold still
(P2 sec. V), and with them the box: the episode stalls.

In ``TURN`` and ``PUSH`` both fingertips hold the box in sticking contact,
so its planar motion is the motion of the two contact points, and the two
tool markers sit above them at the top face's height (``tools/*.sdf``).
The tracker remembers, at the last frame with the box seen, the markers'
positions in the box's metric top-face coordinates (through that frame's
homography ``H_IO``, ``polar_state.object_homography``; no calibration).
While the box is hidden and both markers are seen, the planar rigid
motion that carries the two remembered points onto the markers' current
positions (in the same coordinates) carries the box's corners too:
``predict_corners``. This is P2's prediction through a short loss of a
feature (sec. V), made with what the contact tells instead of ``J_s
qdot``. A box hidden since the approach is where it was last seen when
the fingertips first touch it (nothing moved it before), so the
remembered positions are taken then. Outside contact, or once the box has
not been seen for ``MAX_PREDICTION_S``, it is reported lost as the
detector says.
"""

import math

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from push_servo.pushing.polar_state import (
    apply_homography,
    canonical_corners,
    object_homography,
)

MAX_PREDICTION_S = 3.0
"""The longest the box is predicted from the pushers (s): a contact that
slips makes the prediction drift."""


def rigid_motion_2d(*, points_then, points_now):
    """The planar rigid motion ``(R, t)`` (``p_now = R p_then + t``) that
    carries the segment between two points onto the other (the rotation
    of the segment, the translation of its midpoint)."""
    a = np.asarray(points_then, float).reshape(2, 2)
    b = np.asarray(points_now, float).reshape(2, 2)
    da, db = a[1] - a[0], b[1] - b[0]
    angle = math.atan2(db[1], db[0]) - math.atan2(da[1], da[0])
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s], [s, c]])
    t = b.mean(axis=0) - R @ a.mean(axis=0)
    return R, t


def predict_corners(*, H_IO, markers_obj, markers_now, size) -> np.ndarray:
    """The box's image corners (4, 2) predicted from the markers.

    Args:
        H_IO: the top face's homography at the last frame the box was seen
            (metric object coordinates -> image).
        markers_obj: the two markers then, in those object coordinates.
        markers_now: the two markers now (image pixels).
        size: the box's nominal top-face size (m).
    """
    H_OI = np.linalg.inv(np.asarray(H_IO, float))
    now_obj = apply_homography(H=H_OI, p=np.asarray(markers_now, float))
    R, t = rigid_motion_2d(points_then=markers_obj, points_now=now_obj)
    corners_obj = canonical_corners(size=size) @ R.T + t
    return apply_homography(H=H_IO, p=corners_obj)


class BoxContactTracker(LeafSystem):
    """The box top, predicted from the pushers while it is hidden in
    contact (module docstring).

    .. pydrake_system::

        name: box_tracker
        input_ports:
        - box_corners
        - box_valid
        - markers
        - markers_valid
        - phase
        output_ports:
        - box_corners
        - box_valid
        - predicted

    ``box_corners`` (8) and ``box_valid`` (1) in: ``BoxFeatures`` (or the
    projected features) of the left camera; ``markers`` (4: u, v of each
    arm's marker, left image) and ``markers_valid`` (4: each marker's
    validity in the left and in the right image; all must hold);
    ``phase`` (1): the supervisor's. Out: the same corners and validity
    when the box is seen, the prediction (valid, ``predicted``
    1.0) when it is hidden in contact, else the input's. ``contact_phases``:
    the supervisor's phases in which the fingertips hold the box;
    ``approach_phases``: those in which nothing touches it yet. Updated once per
    camera frame (``period``, ``offset``: after the feature systems).
    """

    def __init__(
        self,
        *,
        box_size,
        period: float,
        offset: float,
        contact_phases,
        approach_phases,
    ):
        super().__init__()
        self.set_name("box_tracker")
        self._size = tuple(float(v) for v in box_size)
        self._contact = frozenset(int(p) for p in contact_phases)
        self._approach = frozenset(int(p) for p in approach_phases)
        self._in = {
            "box_corners": self.DeclareVectorInputPort("box_corners", 8),
            "box_valid": self.DeclareVectorInputPort("box_valid", 1),
            "markers": self.DeclareVectorInputPort("markers", 4),
            "markers_valid": self.DeclareVectorInputPort("markers_valid", 4),
            "phase": self.DeclareVectorInputPort("phase", 1),
        }
        # corners (8), valid, predicted, then the memory: H_IO (9), the
        # markers in its object coordinates (4), whether they were taken
        # in contact, the time the box was last seen and the phase then.
        self._state = self.DeclareDiscreteState(8 + 2 + 9 + 4 + 3)
        for name, rows in (
            ("box_corners", slice(0, 8)),
            ("box_valid", slice(8, 9)),
            ("predicted", slice(9, 10)),
        ):
            self.DeclareVectorOutputPort(
                name,
                rows.stop - rows.start,
                lambda c, o, rows=rows: o.SetFromVector(self._value(c)[rows]),
                {self.discrete_state_ticket(self._state)},
            )
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    def _value(self, context):
        return context.get_discrete_state(self._state).get_value()

    def _update(self, context, discrete_state) -> EventStatus:
        x = self._value(context).copy()
        corners = self._in["box_corners"].Eval(context)
        valid = self._in["box_valid"].Eval(context)[0] > 0.5
        markers = np.asarray(self._in["markers"].Eval(context)).reshape(2, 2)
        markers_ok = bool(np.all(self._in["markers_valid"].Eval(context) > 0.5))
        phase = int(round(self._in["phase"].Eval(context)[0]))
        contact = phase in self._contact
        t = context.get_time()
        if valid:
            H_IO = object_homography(corners=corners, size=self._size)
            x[:8], x[8], x[9] = corners, 1.0, 0.0
            x[10:19] = H_IO.ravel()
            x[23] = float(contact and markers_ok)
            if x[23] > 0.5:
                H_OI = np.linalg.inv(H_IO)
                x[19:23] = apply_homography(H=H_OI, p=markers).ravel()
            x[24], x[25] = t, phase
        elif contact and markers_ok and int(x[25]) in self._approach:
            # Hidden since the approach: nothing has moved the box since it
            # was seen, and the fingertips touch it now.
            H_OI = np.linalg.inv(x[10:19].reshape(3, 3))
            x[19:23] = apply_homography(H=H_OI, p=markers).ravel()
            x[23], x[24], x[25] = 1.0, t, phase
            x[8], x[9] = 1.0, 1.0
        elif (
            contact
            and markers_ok
            and x[23] > 0.5
            and t - x[24] <= MAX_PREDICTION_S
        ):
            x[:8] = predict_corners(
                H_IO=x[10:19].reshape(3, 3),
                markers_obj=x[19:23].reshape(2, 2),
                markers_now=markers,
                size=self._size,
            ).ravel()
            x[8], x[9] = 1.0, 1.0
        else:
            x[8], x[9] = 0.0, 0.0
            if not contact:
                x[23] = 0.0
        discrete_state.set_value(self._state, x)
        return EventStatus.Succeeded()
