"""``PusherAllocation``: desired tool motion in the image (P1 eq. 5, 65-67)."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from push_servo.pushing.allocation import (
    allocate,
    rigid_pushing_point_velocity,
    rigid_tracking_velocity,
    tool_velocity,
)
from push_servo.pushing.control_law import check_reference, reference_point
from push_servo.pushing.plan import PLAN_SIZE, PushPlan
from push_servo.pushing.polar_state import object_homography


class PusherAllocation(LeafSystem):
    """Desired image velocities of the two tool markers.

    Implements P1 eq. (5) (the pushing points' velocities for the object's
    ``(v, omega)``), eq. (65) (tracking of each pushing point along the
    object's ``x`` axis, with ``e = p_tool - p_point``; see ``allocation``)
    and eq. (66)-(67) (their sum in the tool-tip frame, by default the image
    axes). Image pixels, ``v`` down.

    .. pydrake_system::

        name: PusherAllocation
        input_ports:
        - object_velocity
        - object_frame
        - pushing_points
        - tool_left
        - tool_right
        output_ports:
        - tool_velocity_left
        - tool_velocity_right

    Ports:

    - ``object_velocity``: ``[v (px/s), omega (rad/s)]``, from
      ``PolarController``.
    - ``object_frame``: ``[u_G, v_G, y_u, y_v, x_u, x_v]``, likewise.
    - ``pushing_points``: ``[u_L, v_L, u_R, v_R]`` in the current image.
    - ``tool_left``, ``tool_right``: image position of each tool marker.
    - ``tool_velocity_left``, ``tool_velocity_right``: eq. (66)-(67) (px/s);
      zero if any input is not finite (e.g. no plan yet).
    """

    def __init__(
        self,
        *,
        k_e,
        x_F=(1.0, 0.0),
        y_F=(0.0, 1.0),
        box_size=None,
        tracking_deadband=0.0,
        reference="centre",
    ):
        """
        Args:
            k_e: tracking gain of eq. (65) (1/s).
            x_F, y_F: the tool-tip frame axes in the image.
            box_size: if given, eq. (5) is applied in the object's metric
                top-face coordinates (``rigid_pushing_point_velocity``),
                with two more inputs: ``box_corners`` (8) and ``plan`` (a
                ``PushPlan`` vector, ``pushing.plan``).
            tracking_deadband: with ``box_size``, eq. (65) ignores lateral
                offsets below this (m).
            reference: with ``box_size``, the point that moves along ``y``
                and about which the box turns: ``"centre"`` (P1) or
                ``"pushers"``, the midpoint of the two pushing points (see
                ``PolarController``).
        """
        super().__init__()
        self.set_name("pusher_allocation")
        self._k_e = float(k_e)
        self._box_size = None if box_size is None else tuple(box_size)
        self._deadband = float(tracking_deadband)
        self._reference = check_reference(reference)
        self._x_F = np.asarray(x_F, float)
        self._y_F = np.asarray(y_F, float)
        self._ports = {
            name: self.DeclareVectorInputPort(name, size)
            for name, size in (
                ("object_velocity", 2),
                ("object_frame", 6),
                ("pushing_points", 4),
                ("tool_left", 2),
                ("tool_right", 2),
            )
        }
        if self._box_size is not None:
            for name, size in (("box_corners", 8), ("plan", PLAN_SIZE)):
                self._ports[name] = self.DeclareVectorInputPort(name, size)
        inputs = {self.all_input_ports_ticket()}
        # What both outputs share (the inputs, P1's allocation, the plan and
        # the top face's homography), once per change of the inputs.
        self._shared = self.DeclareCacheEntry(
            description="shared",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(None),
                calc=lambda c, v: v.set_value(self._calc_shared(c)),
            ),
            prerequisites_of_calc=inputs,
        )
        inputs = {self._shared.ticket()}
        self.DeclareVectorOutputPort(
            "tool_velocity_left",
            2,
            lambda c, o: self._calc(c, o, 0),
            prerequisites_of_calc=inputs,
        )
        self.DeclareVectorOutputPort(
            "tool_velocity_right",
            2,
            lambda c, o: self._calc(c, o, 1),
            prerequisites_of_calc=inputs,
        )

    def _calc_shared(self, context):
        """(values, allocation, plan, H_IO), or None when an input is not
        finite: the allocation without ``box_size``, else the plan (None
        without one) and the top face's homography."""
        values = {k: p.Eval(context) for k, p in self._ports.items()}
        if not all(np.isfinite(v).all() for v in values.values()):
            return None
        if self._box_size is None:
            # P1's allocation (eq. 5, 65-67); with box_size the outputs
            # are the rigid pushing-point velocities below instead.
            vel, frame, pts = (
                values["object_velocity"],
                values["object_frame"],
                values["pushing_points"],
            )
            out = allocate(
                v=vel[0],
                omega=vel[1],
                G=frame[0:2],
                y_axis=frame[2:4],
                x_axis=frame[4:6],
                p_left=pts[0:2],
                p_right=pts[2:4],
                tool_left=values["tool_left"],
                tool_right=values["tool_right"],
                k_e=self._k_e,
                x_F=self._x_F,
                y_F=self._y_F,
            )
            return values, out, None, None
        plan = PushPlan.from_vector(values["plan"])
        if plan is None:
            return values, None, None, None
        H_IO = object_homography(
            corners=values["box_corners"], size=self._box_size
        )
        return values, None, plan, H_IO

    def _calc(self, context, output, side):
        shared = self._shared.Eval(context)
        if shared is None:
            output.SetFromVector(np.zeros(2))
            return
        values, out, plan, H_IO = shared
        if self._box_size is None:
            output.SetFromVector(
                out.v_tool_left if side == 0 else out.v_tool_right
            )
            return
        if plan is None:
            output.SetFromVector(np.zeros(2))
            return
        vel = values["object_velocity"]
        p_ref = reference_point(
            pushing_obj=plan.p_obj, reference=self._reference
        )
        v_point = rigid_pushing_point_velocity(
            v=vel[0],
            omega=vel[1],
            H_IO=H_IO,
            y_obj=plan.y_obj,
            p_obj=plan.p_obj[side],
            p_ref=p_ref,
        )
        v_track = rigid_tracking_velocity(
            H_IO=H_IO,
            y_obj=plan.y_obj,
            p_obj=plan.p_obj[side],
            p_tool=values["tool_left" if side == 0 else "tool_right"],
            k_e=self._k_e,
            deadband=self._deadband,
        )
        v_track = np.array([v_track @ self._x_F, v_track @ self._y_F])
        output.SetFromVector(
            tool_velocity(
                v_point=v_point, v_track=v_track, x_F=self._x_F, y_F=self._y_F
            )
        )
