"""A perfect marker detector: the true marker projected into the cameras.

For fast studies (parameter sweeps, robustness searches) the cameras and
OpenCV can be replaced by the exact projection of the true marker through
the true cameras, sampled at the camera rate. It is a sensor model, not
controller knowledge: the controller still sees only pixels.
"""

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem


class ProjectedMarkers(LeafSystem):
    """Pixels of a frame's origin in the left and right cameras.

    .. pydrake_system::

        name: ProjectedMarkers
        input_ports:
        - plant_state
        - X_WH
        output_ports:
        - left_pixel
        - right_pixel
        - valid

    ``plant_state`` is the simulated plant's state, ``X_WH`` the true head
    pose; both are ground truth, which is what a camera sees. The outputs
    are held between samples (``period``, like the camera).
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        frame_name: str,
        model_instance,
        K: np.ndarray,
        X_HR: RigidTransform,
        width: int,
        height: int,
        period: float,
    ):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._frame = plant.GetFrameByName(frame_name, model_instance)
        self._K = np.asarray(K, float)
        self._X_HR = X_HR
        self._size = (width, height)
        self._state_port = self.DeclareVectorInputPort(
            "plant_state", plant.num_multibody_states()
        )
        self._head_port = self.DeclareAbstractInputPort(
            "X_WH", Value(RigidTransform())
        )
        # State: left (u, v), right (u, v), valid.
        self._pixels = self.DeclareDiscreteState(5)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=0.0, update=self._update
        )
        for name, start, stop in [
            ("left_pixel", 0, 2),
            ("right_pixel", 2, 4),
            ("valid", 4, 5),
        ]:
            self.DeclareVectorOutputPort(
                name, stop - start, self._out(start, stop), {self.xd_ticket()}
            )

    def _out(self, start, stop):
        def calc(context, output):
            value = context.get_discrete_state(self._pixels).get_value()
            output.SetFromVector(value[start:stop])

        return calc

    def _update(self, context, discrete_state):
        self._plant.SetPositionsAndVelocities(
            self._context, self._state_port.Eval(context)
        )
        p_WM = self._plant.CalcPointsPositions(
            self._context, self._frame, [0, 0, 0], self._plant.world_frame()
        ).ravel()
        X_WL = self._head_port.Eval(context)
        value = np.array(discrete_state.get_vector(self._pixels).value())
        pixels, inside = [], True
        for X_WC in (X_WL, X_WL @ self._X_HR):
            p_CM = X_WC.inverse() @ p_WM
            uvw = self._K @ p_CM
            uv = uvw[:2] / uvw[2]
            inside &= bool(
                p_CM[2] > 0
                and 0 <= uv[0] < self._size[0]
                and 0 <= uv[1] < self._size[1]
            )
            pixels.append(uv)
        if inside:
            value[:4] = np.concatenate(pixels)
        value[4] = 1.0 if inside else 0.0
        discrete_state.get_mutable_vector(self._pixels).SetFromVector(value)
