"""The tracking memory of ``AdaptiveVisualTorqueController`` as a typed
view of its discrete state: named fields (vectors, floats, flags) instead
of hand-kept slices.

``pydrake.common.containers.namedview`` names single entries only; these
fields are vectors too (three visual coordinates, one entry per joint), so
the view is made of small descriptors: each field reads a numpy view of
its slice (or a float, or a bool) and writes through to the vector.
"""

from __future__ import annotations

import numpy as np


class _Vector:
    """A field of :class:`TrackingState`: ``size`` entries (None: one per
    joint), read as a view into the state vector, written through."""

    def __init__(self, size: int | None = None):
        self.size = size

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, view, owner=None):
        if view is None:
            return self
        return view.vector[view.slices[self.name]]

    def __set__(self, view, value):
        view.vector[view.slices[self.name]] = value


class _Scalar(_Vector):
    """A field of one entry, read as a float (indexed, not sliced)."""

    def __init__(self):
        super().__init__(size=1)

    def __get__(self, view, owner=None):
        if view is None:
            return self
        return float(view.vector[view.slices[self.name].start])

    def __set__(self, view, value):
        view.vector[view.slices[self.name].start] = value


class _Flag(_Scalar):
    """A field of one entry, read as a bool (stored as 1.0 / 0.0)."""

    def __get__(self, view, owner=None):
        if view is None:
            return self
        return float(view.vector[view.slices[self.name].start]) > 0.5

    def __set__(self, view, value):
        view.vector[view.slices[self.name].start] = 1.0 if value else 0.0


class TrackingState:
    """Typed view of the controller's 'tracking' discrete state group: the
    sliding integrals, the visual estimate and the hold memory, each field
    a slice of ``vector`` in the order below (changes write through)."""

    int_S = _Vector(3)
    int_tanh = _Vector(3)
    S_s0 = _Vector(3)
    t0 = _Scalar()
    active = _Flag()
    X_hat = _Vector(3)
    X_last = _Vector(3)
    Xdot_bias = _Vector(3)
    t_frame = _Scalar()
    qdot_r_prev = _Vector()
    have_prev = _Flag()
    q_hold = _Vector()
    hold_set = _Flag()
    q_nominal = _Vector()
    q_nominal_set = _Flag()

    def __init__(self, vector: np.ndarray, *, slices: dict[str, slice]):
        self.vector = vector
        self.slices = slices

    @classmethod
    def layout(cls, *, num_joints: int) -> dict[str, slice]:
        """The slice of each field in a vector, for ``num_joints``."""
        slices, start = {}, 0
        for name, field in vars(cls).items():
            if isinstance(field, _Vector):
                size = num_joints if field.size is None else field.size
                slices[name] = slice(start, start + size)
                start += size
        return slices
