"""The tools lean away from each other while the markers are near.

Two fingertips close together on one face put the arms' forearms into
each other when both tools stand vertical (``nominal_arm.TOOL_LEAN_DEG``
gives the figures). Leaning each tool by ``TOOL_LEAN_DEG``, its wrist away
from the other arm (``nominal_arm.tool_axis``), keeps them apart. A lean
costs reach, though: with the markers 0.73-0.80 m apart in a turn of a
large box (wide seed 1002) the leaned right arm stretched to its elbow's
limit in DOWN and its fingertip dived onto the table at 2.6 kN, where the
vertical tool came down as asked. So the lean follows the markers'
distance: full while they are within ``NEAR`` of each other, none beyond
``FAR`` (where vertical tools clear each other by more than 6 cm, the
nominal IK's figure), linear in between. The distance is the triangulated
markers' (``p_ClT``), in the nominal stereo frame the servos share: no
calibration. The arms' links can meet with the markers farther apart
than that (a couple's turn, a retreat past the other arm), so the lean is
also taken, in full, while the arms are near each other
(``control.arm_clearance``: the clearance between their links, on the
optional ``clearance`` input; the full lean within ``FULL`` of each
other, none beyond ``ACTIVE``).
"""

import numpy as np
from pydrake.systems.framework import LeafSystem

from push_servo.control.adaptive_law import Z_DOWN_W
from push_servo.control.arm_clearance import clearance_weight

NEAR = 0.30
"""Markers nearer than this (m): the full lean."""
FAR = 0.40
"""Markers farther than this (m): the tools vertical."""


def lean_factor(*, distance: float) -> float:
    """The share of the full lean at a markers' ``distance`` (m): 1 within
    ``NEAR``, 0 beyond ``FAR`` or for a distance not known (a marker not
    seen), linear in between."""
    if not np.isfinite(distance):
        return 0.0
    return float(np.clip((FAR - distance) / (FAR - NEAR), 0.0, 1.0))


def leaned_axis(*, full_axis: np.ndarray, factor: float) -> np.ndarray:
    """The tool axis (unit, the arm's base frame) leaned by ``factor``
    times the full lean of ``full_axis`` (a unit axis below the
    horizontal), in the same vertical plane."""
    full_axis = np.asarray(full_axis, float)
    angle = factor * np.arccos(np.clip(-full_axis[2], -1.0, 1.0))
    side = np.array([full_axis[0], full_axis[1], 0.0])
    norm = np.linalg.norm(side)
    if norm < 1e-12:
        return Z_DOWN_W.copy()
    return np.cos(angle) * Z_DOWN_W + np.sin(angle) * side / norm


class ToolLean(LeafSystem):
    """Each arm's tool axis from the distance between the two markers and
    the arms' clearance (module note).

    .. pydrake_system::

        name: ToolLean
        input_ports:
        - <arm>_p_ClT
        - clearance (optional)
        output_ports:
        - <arm>_z_des

    ``<arm>_p_ClT`` (3): the arm's triangulated marker in the nominal left
    camera frame (``StereoVisualSpace``); ``clearance`` (1, optional): the
    clearance between the arms (m, ``ArmClearance``), whose
    ``clearance_weight`` is the lean's share while it is the larger;
    ``<arm>_z_des`` (3): the tool axis its torque controller holds, in its
    base frame, for the controller's ``z_des_W`` input. Exactly two arms.
    """

    def __init__(self, *, arms: tuple[str, str], full_axes):
        super().__init__()
        self.set_name("tool_lean")
        if len(arms) != 2:
            raise ValueError("ToolLean needs exactly two arms")
        self._in = [self.DeclareVectorInputPort(f"{a}_p_ClT", 3) for a in arms]
        # Only the markers and the clearance: the axes are cached between
        # their updates, and the 500 Hz torque controllers read the cached
        # values.
        self._clearance = self.DeclareVectorInputPort("clearance", 1)
        tickets = {
            self.input_port_ticket(p.get_index())
            for p in (*self._in, self._clearance)
        }
        for arm, axis in zip(arms, full_axes, strict=True):
            self.DeclareVectorOutputPort(
                f"{arm}_z_des",
                3,
                self._make_calc(np.asarray(axis, float)),
                prerequisites_of_calc=tickets,
            )

    def factor(self, context) -> float:
        """The share of the full lean now."""
        p = [port.Eval(context) for port in self._in]
        factor = lean_factor(distance=float(np.linalg.norm(p[0] - p[1])))
        if self._clearance.HasValue(context):
            clearance = float(self._clearance.Eval(context)[0])
            factor = max(factor, clearance_weight(clearance=clearance))
        return factor

    def _make_calc(self, axis):
        def calc(context, output):
            output.SetFromVector(
                leaned_axis(full_axis=axis, factor=self.factor(context))
            )

        return calc
