"""``PushPlan``: the push direction and the two pushing points of a push.

A plan is chosen once per push (P1 sec. 4-5: the motion direction ``y``
of eq. 57 and the pushing points of eq. 58-61) and latched in the box's
object-fixed coordinates (the top face's metric frame, see
``polar_state.canonical_corners``), so that it moves with the box. The
systems that use it (``PolarController``, ``PusherAllocation``, the
supervisor) carry it on a 7-vector port; this module is the only one that
packs and unpacks that vector.
"""

import dataclasses as dc

import numpy as np

PLAN_SIZE = 7
"""``[status, y_obj (2), P_L (2), P_R (2)]``; status 1 planned, 0 not yet,
-1 refused (no feasible push)."""

_PLANNED, _NONE, _REFUSED = 1.0, 0.0, -1.0


@dc.dataclass(frozen=True)
class PushPlan:
    """One push: the object's motion direction and the pushing points.

    Attributes:
        y_obj: unit motion direction (object coordinates).
        p_obj: ``(2, 2)``, the left and right pushing points ``P_L``,
            ``P_R`` (object coordinates, m; NaN when the plan has none).
    """

    y_obj: np.ndarray
    p_obj: np.ndarray

    @property
    def x_obj(self) -> np.ndarray:
        """The object axis with ``x x y = z`` (along the pushed face)."""
        return np.array([self.y_obj[1], -self.y_obj[0]])

    @property
    def has_points(self) -> bool:
        return bool(np.all(np.isfinite(self.p_obj)))

    def to_vector(self) -> np.ndarray:
        """The port value of this plan."""
        return np.concatenate(
            [[_PLANNED], self.y_obj, np.asarray(self.p_obj).ravel()]
        )

    @staticmethod
    def from_vector(value) -> "PushPlan | None":
        """The plan a port carries, or None while there is none."""
        value = np.asarray(value, float)
        if value[0] != _PLANNED:
            return None
        return PushPlan(y_obj=value[1:3], p_obj=value[3:7].reshape(2, 2))


def no_plan() -> np.ndarray:
    """The port value before the first plan."""
    return np.zeros(PLAN_SIZE)


def refused_plan() -> np.ndarray:
    """The port value when no push is feasible."""
    return np.concatenate([[_REFUSED], np.full(PLAN_SIZE - 1, np.nan)])


def plan_status(value) -> str:
    """``"planned"``, ``"refused"`` or ``"not seen"`` (no plan yet)."""
    return {_PLANNED: "planned", _REFUSED: "refused"}.get(
        float(np.asarray(value)[0]), "not seen"
    )
