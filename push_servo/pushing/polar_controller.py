"""``PolarController``: P1's image-based pushing law as a Drake system."""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from push_servo.pushing.control_law import (
    PolarGains,
    check_reference,
    pusher_levers,
    reference_point,
    saturated_control,
)
from push_servo.pushing.plan import PLAN_SIZE, PushPlan
from push_servo.pushing.polar_state import (
    object_frame_in_image,
    object_homography,
    polar_state_image,
)
from push_servo.pushing.pushing_points import object_to_image


class PolarController(LeafSystem):
    """Polar state and object velocity from the box's image corners.

    Implements P1 eq. (6) on image vectors (``polar_state``) and eq.
    (24)-(25) with ``v >= 0`` and the angular-speed bound of eq. (43)-(44)
    (``control_law``; with ``gains.terminal_rho`` > 0, our terminal mode
    turns the box to the goal heading close to the goal), for the push
    direction and pushing points of a ``PushPlan`` (P1 sec. 4-5, chosen by
    the supervisor's planner and latched in object-fixed coordinates).

    .. pydrake_system::

        name: PolarController
        input_ports:
        - box_corners
        - box_valid
        - plan
        - target_corners
        output_ports:
        - polar_state
        - object_velocity
        - pushing_points
        - object_frame

    Ports (image pixels, ``v`` down; angles counter-clockwise seen from
    above, see ``polar_state``):

    - ``box_corners``: 8-vector ``[u0, v0, ..., u3, v3]``, the top-face
      corners ordered 0..3 counter-clockwise seen from above, corner 0 at
      the box's ``(+x, +y)``.
    - ``box_valid``: 1-vector, > 0.5 when the corners are valid (an
      unconnected port counts as valid).
    - ``plan``: a ``PushPlan`` vector (``pushing.plan``).
    - ``target_corners``: 8-vector, the corners of the goal pose in the
      current image (the target image's, mapped through a zoom by the
      supervisor).
    - ``polar_state``: ``[rho_bar (px), alpha_bar, phi_bar (rad)]``; NaN
      while no plan exists or the corners are invalid.
    - ``object_velocity``: ``[v (px/s), omega (rad/s)]``; zero while no
      plan exists or the corners are invalid (the arms hold still).
    - ``pushing_points``: ``[u_L, v_L, u_R, v_R]``, the plan's pushing
      points mapped into the current image (NaN if none).
    - ``object_frame``: ``[u_G, v_G, y_u, y_v, x_u, x_v]``: the image of
      the reference point (the mass centre ``G`` by default) and the unit
      image directions of the object's motion axis ``y`` and of its ``x``
      axis (for eq. 5 and 65-67).

    With ``reference="pushers"`` (our addition) ``rho``, ``alpha`` and
    ``phi`` are measured at the midpoint of the two pushing points instead
    of ``G`` (``control_law.reference_point``): it is the point two pushers
    drive along ``y`` like a differential drive.

    The outputs are pure functions of the inputs, computed once per camera
    frame (their only prerequisites are the input ports), all four from
    one evaluation of the law held in a cache entry (``evaluation``).
    """

    def __init__(
        self,
        *,
        gains: PolarGains,
        box_size=(1.0, 1.0),
        omega_saturation=True,
        lever="norm",
        reference="centre",
    ):
        """
        Args:
            gains: P1 eq. (24)-(25) gains.
            box_size: the box's nominal top-face size (m) defining the
                object-fixed coordinates (``polar_state.canonical_corners``).
            omega_saturation: apply eq. (43)-(44).
            lever: the eq. (44) distance: ``"norm"``, P1's ``||r||``, or
                ``"lateral"``, the lever arm of eq. (5) about the motion
                direction, ``|(z x r)^T y|``: the exact condition for both
                pushers' forward speeds to stay >= 0 (``||r||`` is a
                sufficient one, up to twice as strict on a box face).
            reference: the point of the unicycle model: ``"centre"``
                (P1's ``G``) or ``"pushers"`` (the midpoint of the pushing
                points; see ``control_law.reference_point``).
        """
        super().__init__()
        self.set_name("polar_controller")
        self._gains = gains
        self._size = tuple(float(s) for s in box_size)
        self._saturate = bool(omega_saturation)
        if lever not in ("norm", "lateral"):
            raise ValueError(f"lever must be 'norm' or 'lateral', not {lever}")
        self._lever = lever
        self._reference = check_reference(reference)
        self._corners_port = self.DeclareVectorInputPort("box_corners", 8)
        self._valid_port = self.DeclareVectorInputPort("box_valid", 1)
        self._plan_port = self.DeclareVectorInputPort("plan", PLAN_SIZE)
        self._target_port = self.DeclareVectorInputPort("target_corners", 8)
        inputs = {self.all_input_ports_ticket()}
        # The law, evaluated once per change of the inputs for all four
        # outputs (each output evaluated it anew before).
        self._evaluation = self.DeclareCacheEntry(
            description="evaluation",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make((None,)),
                calc=lambda c, v: v.set_value((self._evaluate(c),)),
            ),
            prerequisites_of_calc=inputs,
        )
        evaluated = {self._evaluation.ticket()}
        for name, size, calc in (
            ("polar_state", 3, self._calc_polar_state),
            ("object_velocity", 2, self._calc_object_velocity),
            ("pushing_points", 4, self._calc_pushing_points),
            ("object_frame", 6, self._calc_frame),
        ):
            self.DeclareVectorOutputPort(
                name, size, calc, prerequisites_of_calc=evaluated
            )

    def _valid(self, context):
        if not self._valid_port.HasValue(context):
            return True
        return bool(self._valid_port.Eval(context)[0] > 0.5)

    def _corners(self, context):
        return np.asarray(self._corners_port.Eval(context), float).reshape(4, 2)

    def _evaluated(self, context):
        """``_evaluate``'s result, from the cache entry."""
        return self._evaluation.Eval(context)[0]

    def _evaluate(self, context):
        """``(x_bar, command, pushing image points, frame)`` or None."""
        plan = PushPlan.from_vector(self._plan_port.Eval(context))
        if plan is None or not self._valid(context):
            return None
        y_obj = plan.y_obj
        H_IO = object_homography(
            corners=self._corners(context), size=self._size
        )
        q = reference_point(pushing_obj=plan.p_obj, reference=self._reference)
        G, y_bar = object_frame_in_image(H_IO=H_IO, y_obj=y_obj, origin=q)
        x_axis = object_frame_in_image(
            H_IO=H_IO, y_obj=np.array([y_obj[1], -y_obj[0]]), origin=q
        )[1]
        target = np.asarray(self._target_port.Eval(context), float)
        H_T = object_homography(corners=target.reshape(4, 2), size=self._size)
        G_star, y_star = object_frame_in_image(H_IO=H_T, y_obj=y_obj, origin=q)
        x_bar = polar_state_image(G=G, G_star=G_star, y=y_bar, y_star=y_star)
        p_img = np.full((2, 2), np.nan)
        r_left = r_right = math.inf
        if plan.has_points:
            p_img = object_to_image(H_IO=H_IO, p=plan.p_obj)
            if self._saturate:
                r_left, r_right = pusher_levers(
                    G=G, y=y_bar, p_img=p_img, lever=self._lever
                )
        cmd = saturated_control(
            x_bar=x_bar, gains=self._gains, r_left=r_left, r_right=r_right
        )
        frame = np.concatenate([G, y_bar, x_axis])
        return x_bar, cmd, p_img, frame

    def _calc_polar_state(self, context, output):
        out = self._evaluated(context)
        output.SetFromVector(np.full(3, np.nan) if out is None else out[0])

    def _calc_object_velocity(self, context, output):
        out = self._evaluated(context)
        if out is None:
            output.SetFromVector(np.zeros(2))
        else:
            output.SetFromVector([out[1].v, out[1].omega])

    def _calc_pushing_points(self, context, output):
        out = self._evaluated(context)
        output.SetFromVector(
            np.full(4, np.nan) if out is None else out[2].ravel()
        )

    def _calc_frame(self, context, output):
        out = self._evaluated(context)
        output.SetFromVector(np.full(6, np.nan) if out is None else out[3])
