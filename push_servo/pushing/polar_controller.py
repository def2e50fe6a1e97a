"""``PolarController``: P1's image-based pushing law as a Drake system."""

import math

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from push_servo.pushing.control_law import (
    PolarGains,
    check_reference,
    pusher_levers,
    reference_point,
    saturated_control,
)
from push_servo.pushing.polar_state import (
    object_frame_in_image,
    object_homography,
    polar_state_image,
)
from push_servo.pushing.push_direction import choose_push_direction
from push_servo.pushing.pushing_points import (
    DEFAULT_DELTA_GAMMA,
    box_pushing_points,
    object_to_image,
)

_PLAN_SIZE = 7  # [latched, y_obj (2), P_L (2), P_R (2)] in object coords


class PolarController(LeafSystem):
    """Polar state and object velocity from the box's image corners.

    Implements P1 eq. (6) on image vectors (``polar_state``), eq. (24)-(25)
    with ``v >= 0`` and the angular-speed bound of eq. (43)-(44)
    (``control_law``; with ``gains.terminal_rho`` > 0, our terminal mode
    turns the box to the goal heading close to the goal), the push
    direction of sec. 4 restricted to pushable directions
    (``push_direction``, eq. 55-57 and 59) and the pushing points of sec. 5
    (``pushing_points``, eq. 58-61), latched in object-fixed coordinates.

    .. pydrake_system::

        name: PolarController
        input_ports:
        - box_corners
        - box_valid
        - plan (optional)
        - target_transfer (optional)
        - target_corners (optional)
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
    - ``plan`` (optional): ``[status, y_obj (2), P_L (2), P_R (2)]`` in
      object coordinates, made elsewhere (``PushSupervisor``); status 1 is
      a plan, 0 none yet. When connected it replaces the internal latch.
    - ``target_transfer`` (optional): 9-vector ``H_CT``, row-major, mapping
      target-image pixels into the current image (a zoom; see
      ``perception.fiducials``); the target is used as mapped.
    - ``target_corners`` (optional): 8-vector, the corners of the pose to
      push towards, in the current image (``PushSupervisor``'s current
      stage: an intermediate pose, or the goal); when connected it replaces
      the target image and ``target_transfer``.
    - ``polar_state``: ``[rho_bar (px), alpha_bar, phi_bar (rad)]``; NaN
      while no plan exists or the corners are invalid.
    - ``object_velocity``: ``[v (px/s), omega (rad/s)]``; zero while no
      plan exists, the plan is infeasible or the corners are invalid (the
      arms hold still).
    - ``pushing_points``: ``[u_L, v_L, u_R, v_R]``, the latched pushing
      points mapped into the current image (NaN if none).
    - ``object_frame``: ``[u_G, v_G, y_u, y_v, x_u, x_v]``: the image of
      the reference point (the mass centre ``G`` by default) and the unit
      image directions of the object's motion axis ``y`` and of its ``x``
      axis (for eq. 5 and 65-67).

    With ``reference="pushers"`` (our addition) ``rho``, ``alpha`` and
    ``phi`` are measured at the midpoint of the two pushing points instead
    of ``G`` (``control_law.reference_point``): it is the point two pushers
    drive along ``y`` like a differential drive.

    The plan (the object-fixed motion direction ``y_obj`` and the pushing
    points) is either given as parameters, or chosen from the first valid
    sample and latched in the discrete state by a periodic update (period
    ``update_period``). Before it is latched, the outputs use the plan that
    the next update would latch (a pure function of the current input), so
    a context with fixed inputs can be evaluated directly. The target
    corners are a parameter: they come from the target image, rendered
    once.
    """

    def __init__(
        self,
        *,
        target_corners,
        gains: PolarGains,
        box_size=(1.0, 1.0),
        mu=0.5,
        delta_gamma=DEFAULT_DELTA_GAMMA,
        y_obj=None,
        pushing_points_obj=None,
        omega_saturation=True,
        lever="norm",
        reference="centre",
        update_period=0.04,
        reachable=None,
        direction_samples=720,
    ):
        """
        Args:
            target_corners: ``(4, 2)`` or 8-vector, target image corners.
            gains: P1 eq. (24)-(25) gains.
            box_size: the box's nominal top-face size (m) defining the
                object-fixed coordinates (``polar_state.canonical_corners``).
            mu: pusher-box friction coefficient (eq. 59); None for an
                object that can be pushed in any direction.
            delta_gamma: eq. (60)-(61) margin (rad).
            y_obj: optional fixed motion direction in object coordinates.
            pushing_points_obj: optional ``(2, 2)`` ``P_L``, ``P_R`` in
                object coordinates; computed from ``y_obj`` if omitted.
            omega_saturation: apply eq. (43)-(44).
            lever: the eq. (44) distance: ``"norm"``, P1's ``||r||``, or
                ``"lateral"``, the lever arm of eq. (5) about the motion
                direction, ``|(z x r)^T y|``: the exact condition for both
                pushers' forward speeds to stay >= 0 (``||r||`` is a
                sufficient one, up to twice as strict on a box face).
            reference: the point of the unicycle model: ``"centre"``
                (P1's ``G``) or ``"pushers"`` (the midpoint of the pushing
                points; see ``control_law.reference_point``).
            update_period: period of the latching update (s).
            reachable: optional predicate for ``choose_push_direction``.
            direction_samples: candidate directions on the circle.
        """
        super().__init__()
        self.set_name("polar_controller")
        self._target = np.asarray(target_corners, float).reshape(4, 2)
        self._gains = gains
        self._size = tuple(float(s) for s in box_size)
        self._mu = mu
        self._delta_gamma = float(delta_gamma)
        self._saturate = bool(omega_saturation)
        if lever not in ("norm", "lateral"):
            raise ValueError(f"lever must be 'norm' or 'lateral', not {lever}")
        self._lever = lever
        self._reference = check_reference(reference)
        self._reachable = reachable
        self._samples = int(direction_samples)
        H_T = object_homography(corners=self._target, size=self._size)
        self._H_T = H_T
        self._memo = (None, None)
        plan = np.zeros(_PLAN_SIZE)
        if y_obj is not None:
            y_obj = np.asarray(y_obj, float) / np.linalg.norm(y_obj)
            if pushing_points_obj is None and mu is not None:
                pts = box_pushing_points(
                    size=self._size,
                    y_obj=y_obj,
                    mu=mu,
                    delta_gamma=self._delta_gamma,
                )
                pushing_points_obj = np.stack([pts.p_left, pts.p_right])
            if pushing_points_obj is None:
                pushing_points_obj = np.full((2, 2), np.nan)
            plan = np.concatenate(
                [[1.0], y_obj, np.asarray(pushing_points_obj, float).ravel()]
            )
        self._corners_port = self.DeclareVectorInputPort("box_corners", 8)
        self._valid_port = self.DeclareVectorInputPort("box_valid", 1)
        # Optional: a plan made elsewhere (e.g. by a supervisor that knows
        # which directions the arms reach): [status, y_obj (2), P_L (2),
        # P_R (2)] in object coordinates, status 1 feasible, 0 none yet.
        # When connected it replaces the internal latch.
        self._plan_port = self.DeclareVectorInputPort("plan", _PLAN_SIZE)
        # Optional: H_CT (row-major 3x3), the map of target-image pixels to
        # the current image (perception.fiducials.TargetTransfer), for a
        # camera whose zoom changes.
        self._transfer_port = self.DeclareVectorInputPort("target_transfer", 9)
        # Optional: the corners to push towards, in the current image.
        self._stage_port = self.DeclareVectorInputPort("target_corners", 8)
        self._plan_index = self.DeclareDiscreteState(plan)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=update_period, offset_sec=0.0, update=self._latch
        )
        # The outputs change only with the features and the latched plan,
        # so they are computed once per camera frame, not at every step.
        inputs_and_plan = {self.all_input_ports_ticket(), self.xd_ticket()}
        for name, size, calc in (
            ("polar_state", 3, self._calc_polar_state),
            ("object_velocity", 2, self._calc_object_velocity),
            ("pushing_points", 4, self._calc_pushing_points),
            ("object_frame", 6, self._calc_frame),
        ):
            self.DeclareVectorOutputPort(
                name, size, calc, prerequisites_of_calc=inputs_and_plan
            )

    # The plan -----------------------------------------------------------

    def _valid(self, context):
        if not self._valid_port.HasValue(context):
            return True
        return bool(self._valid_port.Eval(context)[0] > 0.5)

    def _plan_from(self, corners):
        key = corners.tobytes()
        if self._memo[0] == key:
            return self._memo[1]
        choice = choose_push_direction(
            corners=corners,
            target_corners=self._target,
            gains=self._gains,
            size=self._size,
            mu=self._mu,
            delta_gamma=self._delta_gamma,
            reachable=self._reachable,
            n_samples=self._samples,
        )
        if not choice.feasible:
            plan = np.full(_PLAN_SIZE, np.nan)
            plan[0] = -1.0  # latched as infeasible
        else:
            pts = np.full((2, 2), np.nan)
            if choice.pushing is not None:
                pts = np.stack([choice.pushing.p_left, choice.pushing.p_right])
            plan = np.concatenate([[1.0], choice.y_obj, pts.ravel()])
        self._memo = (key, plan)
        return plan

    def _current_plan(self, context):
        """The latched plan, or the one the next update would latch."""
        if self._plan_port.HasValue(context):
            plan = self._plan_port.Eval(context)
            return plan if plan[0] != 0.0 else None
        plan = context.get_discrete_state(self._plan_index).get_value()
        if plan[0] != 0.0:
            return plan
        if not self._valid(context):
            return None
        return self._plan_from(self._corners(context))

    def _target_homography(self, context):
        """Object -> image homography of the target, in the current image
        when ``target_transfer`` is connected; the homography of
        ``target_corners`` when that is connected."""
        if self._stage_port.HasValue(context):
            corners = np.asarray(self._stage_port.Eval(context), float)
            return object_homography(
                corners=corners.reshape(4, 2), size=self._size
            )
        if not self._transfer_port.HasValue(context):
            return self._H_T
        H_CT = np.asarray(self._transfer_port.Eval(context), float)
        return H_CT.reshape(3, 3) @ self._H_T

    def _corners(self, context):
        return np.asarray(self._corners_port.Eval(context), float).reshape(4, 2)

    def _latch(self, context, discrete_state):
        plan = context.get_discrete_state(self._plan_index).get_value()
        if self._plan_port.HasValue(context):
            return EventStatus.Succeeded()
        if plan[0] == 0.0 and self._valid(context):
            discrete_state.get_mutable_vector(self._plan_index).SetFromVector(
                self._plan_from(self._corners(context))
            )
        return EventStatus.Succeeded()

    # The law ------------------------------------------------------------

    def _evaluate(self, context):
        """``(x_bar, command, pushing image points, frame)`` or None."""
        plan = self._current_plan(context)
        if plan is None or plan[0] != 1.0 or not self._valid(context):
            return None
        y_obj = plan[1:3]
        pushing = plan[3:7].reshape(2, 2)
        H_IO = object_homography(
            corners=self._corners(context), size=self._size
        )
        q = reference_point(plan=plan, reference=self._reference)
        G, y_bar = object_frame_in_image(H_IO=H_IO, y_obj=y_obj, origin=q)
        x_axis = object_frame_in_image(
            H_IO=H_IO, y_obj=np.array([y_obj[1], -y_obj[0]]), origin=q
        )[1]
        G_star, y_star = object_frame_in_image(
            H_IO=self._target_homography(context), y_obj=y_obj, origin=q
        )
        x_bar = polar_state_image(G=G, G_star=G_star, y=y_bar, y_star=y_star)
        p_img = np.full((2, 2), np.nan)
        r_left = r_right = math.inf
        if np.isfinite(pushing).all():
            p_img = object_to_image(H_IO=H_IO, p=pushing)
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
        out = self._evaluate(context)
        output.SetFromVector(np.full(3, np.nan) if out is None else out[0])

    def _calc_object_velocity(self, context, output):
        out = self._evaluate(context)
        if out is None:
            output.SetFromVector(np.zeros(2))
        else:
            output.SetFromVector([out[1].v, out[1].omega])

    def _calc_pushing_points(self, context, output):
        out = self._evaluate(context)
        output.SetFromVector(
            np.full(4, np.nan) if out is None else out[2].ravel()
        )

    def _calc_frame(self, context, output):
        out = self._evaluate(context)
        output.SetFromVector(np.full(6, np.nan) if out is None else out[3])
