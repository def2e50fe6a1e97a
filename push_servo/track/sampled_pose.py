"""A pose sampled at the camera rate, so the visual target moves with the
images.

The visual target X_sd of the track task is the desired path as the true
cameras show it (``DesiredVisualTrajectory``). When the head moves, the
target in the images changes with the first image taken from the new pose,
not before. Fed the head pose directly, X_sd would switch at the instant
of the move while the controller, whose update at that instant still reads
the previous frame's features, compares it with the old X_s: a one-tick
visual error of tens of pixels whose finite-difference derivative
(qddot_r) kicks the arm. Sampling the head pose with the cameras' period
and phase, as a discrete update of the same instant, makes the target and
the measurement switch together.
"""

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem


class SampledPose(LeafSystem):
    """Samples and holds a ``RigidTransform`` input.

    .. pydrake_system::

        name: SampledPose
        input_ports:
        - X_in
        output_ports:
        - X_out

    The pose is sampled at initialization and by a periodic discrete update
    (``period``, ``offset``), and held in between (discrete state: the
    rotation matrix, column-major, then the translation).
    """

    def __init__(self, *, period: float, offset: float = 0.0):
        super().__init__()
        self._input = self.DeclareAbstractInputPort(
            "X_in", Value(RigidTransform())
        )
        X0 = RigidTransform()
        self._state = self.DeclareDiscreteState(_to_vector(X0))
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=offset, update=self._sample
        )
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        self.DeclareAbstractOutputPort(
            "X_out",
            lambda: Value(RigidTransform()),
            self._calc,
            prerequisites_of_calc={self.xd_ticket()},
        )

    def _sample(self, context, discrete_state):
        X = self._input.Eval(context)
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            _to_vector(X)
        )

    def _calc(self, context, output):
        x = context.get_discrete_state(self._state).get_value()
        output.set_value(_from_vector(np.asarray(x)))


def _to_vector(X: RigidTransform) -> np.ndarray:
    return np.concatenate(
        [X.rotation().matrix().reshape(-1, order="F"), X.translation()]
    )


def _from_vector(x: np.ndarray) -> RigidTransform:
    R = x[:9].reshape(3, 3, order="F")
    return RigidTransform(RotationMatrix(R), x[9:12])
