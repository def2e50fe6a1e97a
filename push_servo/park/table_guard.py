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

``keep_off_table`` reads it once per update, after the phase's step:
when an arm's fingertip is under ``FLOOR`` above the table, a moving arm
(its segment) is sent from where its marker stands up by what it lacks,
and a touching arm's desired point (TURN, PUSH: a centimetre or two
ahead of the marker, a short way) is raised so that it ends on the floor
(the way taken into the base frame through ``ArmBase.A_ClB``). LIFT and
RETREAT, which move away from the table, go on unless that map reads
their way as going down. Only the measured height sets the guard off,
and a moving arm rises from where it stands, not to a prediction of its
move's end: the first version raised the segment's end by the shortfall
it predicted there, through the reconstruction's map, and where that
map was still the prior's (wide 1013 at 5 s, 20 deg off) over a long way
the raise drove the fingertip down, which called for more raise (771 N
on the table). Sent up from where it stands by a map within 90 deg of
the truth, the fingertip rises, and the guard stops once it stands on
the floor.
"""

import numpy as np

from push_servo.park.frame import Frame
from push_servo.park.motion import start_segment
from push_servo.park.phases import Phase, Setup, SupervisorState

FLOOR = 0.015
"""The fingertip's underside over the table (m) below which an arm headed
lower is held: half of what the lowest push leaves it (a 0.10 m box
pushed at mid-height, ``top_plane.push_height``: 0.03 m)."""
Z_UP = np.array([0.0, 0.0, 1.0])
RISING = (Phase.LIFT, Phase.RETREAT)
"""The moves away from the table, left to go on from under the floor
unless the base's map reads their way as going down."""


def fingertip_clearance(*, X_WB, p_BT, marker_above_fingertip, radius):
    """The fingertip's underside above the table (m): the marker's height
    ``p_BT`` (base frame) through the base's pose on the table ``X_WB``,
    less the way down to the fingertip's centre (the tool upright: its
    lowest) and the fingertip's ``radius``."""
    p_WT = X_WB.multiply(np.asarray(p_BT, float))
    return float(p_WT[2]) - marker_above_fingertip - radius


def descent(*, target, p_ClT, base, R_WB) -> float:
    """How far (m) the way from the marker at ``p_ClT`` to ``target``
    (nominal 3-D) goes down in the world, as the base's map ``A_ClB``
    reads it (negative: up)."""
    way = np.asarray(target, float) - np.asarray(p_ClT, float)
    return -float((R_WB @ np.linalg.solve(base.A_ClB, way))[2])


def keep_off_table(
    frame: Frame, state: SupervisorState, setup: Setup, *, phase: Phase
) -> None:
    """Sends each arm whose fingertip is under ``FLOOR`` up to the floor
    (module note), in ``phase`` (the step's); a no-op without the arms'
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
        target = arm.pd if touching else arm.p1
        R_WB = X_WB.rotation().matrix()
        drop = descent(target=target, p_ClT=p, base=base, R_WB=R_WB)
        if clearance >= FLOOR or (phase in RISING and not drop > 0.0):
            continue
        up = base.A_ClB @ (R_WB.T @ Z_UP)  # 1 m up, in the reconstruction
        if touching:
            # The desired point leads the marker by a centimetre or two:
            # its way is short, and it keeps its way along the face.
            arm.pd = arm.pd + max(0.0, FLOOR - clearance + drop) * up
        else:
            start_segment(
                arm,
                start=p,
                end=np.asarray(p, float) + (FLOOR - clearance) * up,
                clock=state.clock,
                speed=None,
                min_time=setup.config.min_segment_time,
            )
