"""Keeping the fingertips off the table, from the arms' own kinematics.

The waypoints stand at heights over the box's top plane in the nominal
reconstruction, which is not metric: from shipped seed 6518's head a
CONTACT move, level in the reconstruction, took a fingertip down onto the
table (184 N), and wide seed 1013's first CONTACT put one there at 1.2 kN.
The arms know better: they stand on the table (the cell's layout,
``SupervisorModels.X_WB``, the table top at the world's z = 0), so the
nominal forward kinematics of their own joints (``ArmBase.p_BT``) gives
each fingertip's height above the table to the kinematics' accuracy,
with no camera in it.

``keep_off_table`` reads it once per update, after the phase's step, and
takes each arm's target (the segment's end ``p1``; in TURN and PUSH the
desired point ``pd``) up along the base's vertical (through the map
``ArmBase.A_ClB`` of the base's ways into the reconstruction near the
marker) where the fingertip would end lower than ``FLOOR`` above the
table: the way from the marker to the target is what enters, and it is
short by the end of a move, so the floor is met to the kinematics'
accuracy where it matters. A target above the floor is left alone.
"""

import numpy as np

from push_servo.park.frame import Frame
from push_servo.park.phases import Phase, Setup, SupervisorState

FLOOR = 0.015
"""The lowest the supervisor lets a fingertip's underside be sent over the
table (m): half of what the lowest push leaves it (a 0.10 m box pushed at
mid-height, ``top_plane.push_height``: 0.03 m)."""
Z_UP = np.array([0.0, 0.0, 1.0])


def fingertip_clearance(*, X_WB, p_BT, marker_above_fingertip, radius):
    """The fingertip's underside above the table (m): the marker's height
    ``p_BT`` (base frame) through the base's pose on the table ``X_WB``,
    less the way down to the fingertip's centre (the tool upright: its
    lowest) and the fingertip's ``radius``."""
    p_WT = X_WB.multiply(np.asarray(p_BT, float))
    return float(p_WT[2]) - marker_above_fingertip - radius


def raised_target(*, target, p_ClT, base, R_WB, clearance, floor=FLOOR):
    """``target`` (nominal 3-D) raised along the base's vertical so that a
    fingertip ``clearance`` above the table now ends at least ``floor``
    above it when its marker moves from ``p_ClT`` to the target."""
    target = np.asarray(target, float)
    way_W = R_WB @ np.linalg.solve(base.A_ClB, target - p_ClT)
    short = floor - (clearance + float(way_W[2]))
    if not short > 0.0:
        return target
    up_Cl = base.A_ClB @ (R_WB.T @ Z_UP)
    return target + short * up_Cl


def keep_off_table(
    frame: Frame, state: SupervisorState, setup: Setup, *, phase: Phase
) -> None:
    """Raises each arm's target whose fingertip would end under ``FLOOR``
    (module note) in ``phase`` (the step's); a no-op without the arms'
    bases or the cell's layout."""
    models = setup.models
    if frame.bases is None or len(models.X_WB) != len(state.arms):
        return
    touching = phase in (Phase.TURN, Phase.PUSH)
    for p, valid, base, X_WB, arm in zip(
        frame.p_ClT,
        frame.markers_valid,
        frame.bases,
        models.X_WB,
        state.arms,
        strict=True,
    ):
        if not valid:
            continue
        clearance = fingertip_clearance(
            X_WB=X_WB,
            p_BT=base.p_BT,
            marker_above_fingertip=models.marker_above_fingertip,
            radius=setup.config.fingertip_radius,
        )
        R_WB = X_WB.rotation().matrix()
        if touching:
            arm.pd = raised_target(
                target=arm.pd,
                p_ClT=p,
                base=base,
                R_WB=R_WB,
                clearance=clearance,
            )
        else:
            arm.p1 = raised_target(
                target=arm.p1,
                p_ClT=p,
                base=base,
                R_WB=R_WB,
                clearance=clearance,
            )
