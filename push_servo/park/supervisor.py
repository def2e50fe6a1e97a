"""``PushSupervisor``: plans the pushes and sequences the two arms.

The supervisor turns P1's image-space pushing (the polar law and pusher
allocation) into desired tool-marker trajectories in P2's 3-D visual
space, which the adaptive torque controllers track. It sees only what the
controller may see: feature pixels, the controllers' own triangulated
marker positions and the nominal stereo model.

This module holds the system: its ports, and one periodic update that
reads every input into a ``Frame`` and calls ``steps.advance``. The
phases, their transitions and the memory are in ``park.phases``; the
steps in ``park.approach``, ``park.push_phase`` and ``park.turn_phase``;
the planner in ``park.planner``. ``docs/architecture.md`` draws the whole.
"""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem, ValueProducer

from push_servo.park.desired import DesiredPath
from push_servo.park.frame import Frame
from push_servo.park.phases import (
    ArmState,
    Phase,
    Setup,
    StateView,
    SupervisorModels,
    SupervisorState,
    initial_state,
    pack,
    target_in_view,
    unpack_state,
)
from push_servo.park.reach import arm_base, sheared_bases
from push_servo.park.steps import advance
from push_servo.pushing.plan import PLAN_SIZE
from push_servo.scene.scenario import ParkConfig

SIDES = ("left", "right")


class PushSupervisor(LeafSystem):
    """Plans the pushes and sequences the arms (see the module docstring
    and ``docs/architecture.md``).

    .. pydrake_system::

        name: push_supervisor
        input_ports:
        - box_corners_left
        - box_valid_left
        - box_corners_right
        - box_valid_right
        - <arm>_marker_pixel (one per arm)
        - <arm>_marker_valid
        - <arm>_marker_seen
        - <arm>_p_ClT
        - <arm>_R_ClB (optional)
        - <arm>_p_BT (optional)
        - polar_state
        - object_velocity
        - object_frame
        - tool_velocity_left
        - tool_velocity_right
        - target_transfer (optional)
        - fiducials_seen (optional)
        - arms_clearance (optional)
        - arms_closing (optional)
        output_ports:
        - plan
        - prediction
        - target_corners
        - phase
        - outcome
        - tool_left
        - tool_right
        - <arm>_desired
        - <arm>_enable

    - ``box_corners_*``, ``box_valid_*``: ``BoxFeatures`` of each camera.
    - ``<arm>_marker_pixel`` (left image: seen, or projected from the
      monocular fix), ``<arm>_marker_valid`` (the marker's point known: a
      stereo fix, or one image and the arm's motion, or for a short loss
      the arm's motion alone), ``<arm>_marker_seen`` (an image sees it
      now) and ``<arm>_p_ClT``
      (that point, nominal rig): the arm's ``StereoVisualSpace``.
    - ``<arm>_R_ClB`` (optional, 9, row-major): the servo's estimate of
      the arm base's orientation in the left camera frame (P2 eq. 15);
      ``<arm>_p_BT`` (optional): the marker in the arm's base frame by the
      nominal arm's forward kinematics. With both, the planner asks no
      arm to push beyond its reach (``park.reach``).
    - ``polar_state``, ``object_velocity``, ``object_frame``:
      ``PolarController``; ``tool_velocity_*``: ``PusherAllocation``.
    - ``target_transfer`` (optional, ``perception.fiducials``): ``H_CT``,
      the map of target-image pixels into the current image when the zoom
      changes; the plan then uses the mapped target, and the stored 3-D
      points are re-expressed (``steps.follow_zoom``). ``fiducials_seen``
      (optional, 1): whether ``H_CT`` was measured at the last frame
      (``TargetTransfer``); after a move of the head no plan is made until
      it is (``Outcome.GOAL_LOST`` if it is not in time).
    - ``arms_clearance`` (optional, 1): how near the arms are to each
      other (m, ``control.arm_clearance.ArmClearance``); a turn or a push
      that brings them nearer than ``arm_clearance.STOP`` ends there.
      ``arms_closing`` (optional, 2): each arm's share of the speed at
      which it shrinks (m/s); on the way between contacts the arm that
      closes in gives way (``park.give_way``).
    - ``plan``: the current ``PushPlan`` (``pushing.plan``);
      ``prediction``: the planner's rollout verdict; ``target_corners``:
      the goal in the current image; ``phase``: a ``Phase``; ``outcome``:
      an ``Outcome`` (RUNNING until the episode ends).
    - ``tool_left``, ``tool_right``: the markers of the arms that take the
      left and right pushing points, for ``PusherAllocation``.
    - ``<arm>_desired``: ``X_sd`` and ``Xdot_sd`` (3 each), the desired
      marker point and velocity in P2's 3-D visual space (one port, so
      one evaluation per tick; ``park.desired``); ``<arm>_enable``: 0
      while the arm must hold still (features lost, or WAIT).
    """

    def __init__(
        self,
        *,
        arms: tuple[str, str],
        models: SupervisorModels,
        config: ParkConfig,
        period: float,
        offset: float,
    ):
        super().__init__()
        self.set_name("push_supervisor")
        self._arms = tuple(arms)
        self._models = models
        self._setup = Setup(models=models, config=config, period=period)
        self._in = {}
        for side in SIDES:
            for name, size in (("box_corners", 8), ("box_valid", 1)):
                key = f"{name}_{side}"
                self._in[key] = self.DeclareVectorInputPort(key, size)
        for arm in self._arms:
            for name, size in (
                ("marker_pixel", 2),
                ("marker_valid", 1),
                ("marker_seen", 1),
                ("p_ClT", 3),
                ("R_ClB", 9),
                ("p_BT", 3),
            ):
                key = f"{arm}_{name}"
                self._in[key] = self.DeclareVectorInputPort(key, size)
        for name, size in (
            ("polar_state", 3),
            ("object_velocity", 2),
            ("object_frame", 6),
            ("tool_velocity_left", 2),
            ("tool_velocity_right", 2),
            ("target_transfer", 9),
            ("fiducials_seen", 1),
            ("arms_clearance", 1),
            ("arms_closing", 2),
        ):
            self._in[name] = self.DeclareVectorInputPort(name, size)

        state = initial_state(num_arms=len(self._arms))
        self._global = self.DeclareDiscreteState(pack(state))
        self._arm_state = [
            self.DeclareDiscreteState(pack(a)) for a in state.arms
        ]
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=offset, update=self._update
        )
        xd = {self.xd_ticket()}
        self.DeclareVectorOutputPort(
            "plan",
            PLAN_SIZE,
            lambda c, o: o.SetFromVector(self._view(c).plan),
            prerequisites_of_calc=xd,
        )
        self.DeclareVectorOutputPort(
            "prediction",
            4,
            lambda c, o: o.SetFromVector(self._view(c).prediction),
            prerequisites_of_calc=xd,
        )
        self.DeclareVectorOutputPort(
            "phase",
            1,
            lambda c, o: o.SetFromVector([float(self._view(c).phase)]),
            prerequisites_of_calc=xd,
        )
        self.DeclareVectorOutputPort(
            "outcome",
            1,
            lambda c, o: o.SetFromVector([float(self._view(c).outcome)]),
            prerequisites_of_calc=xd,
        )
        transfer = self.input_port_ticket(
            self._in["target_transfer"].get_index()
        )
        self.DeclareVectorOutputPort(
            "target_corners",
            8,
            lambda c, o: o.SetFromVector(
                target_in_view(
                    models=self._models, transfer=self._transfer(c)
                ).ravel()
            ),
            prerequisites_of_calc={transfer},
        )
        markers = {
            self.input_port_ticket(self._in[f"{arm}_marker_pixel"].get_index())
            for arm in self._arms
        }
        for pusher, side in enumerate(SIDES):
            self.DeclareVectorOutputPort(
                f"tool_{side}",
                2,
                self._make_tool_calc(pusher),
                prerequisites_of_calc=xd | markers,
            )
        for i, arm in enumerate(self._arms):
            # What stays fixed of the desired point between updates, read
            # out of the state once per update (park.desired).
            segment = self.DeclareCacheEntry(
                description=f"{arm}_segment",
                value_producer=ValueProducer(
                    allocate=lambda: AbstractValue.Make(None),
                    calc=self._make_segment_calc(i),
                ),
                prerequisites_of_calc=xd,
            )
            # X_sd and Xdot_sd move with time between updates, so they are
            # computed at each tick that asks, once for both.
            self.DeclareVectorOutputPort(
                f"{arm}_desired",
                6,
                self._make_desired_calc(segment),
                prerequisites_of_calc={segment.ticket(), self.time_ticket()},
            )
            self.DeclareVectorOutputPort(
                f"{arm}_enable",
                1,
                self._calc_enable,
                prerequisites_of_calc=xd,
            )

    # -- the state ---------------------------------------------------------

    def get_state(self, context) -> SupervisorState:
        """The supervisor's memory in ``context`` (a copy)."""
        return unpack_state(
            vector=context.get_discrete_state(self._global).get_value(),
            arms=[
                context.get_discrete_state(i).get_value()
                for i in self._arm_state
            ],
        )

    def set_state(self, context, state: SupervisorState) -> None:
        """Puts ``state`` into ``context`` (tests, scripted starts)."""
        context.SetDiscreteState(self._global, pack(state))
        for i, arm in zip(self._arm_state, state.arms, strict=True):
            context.SetDiscreteState(i, pack(arm))

    def _view(self, context) -> StateView:
        vector = context.get_discrete_state(self._global).get_value()
        return StateView(SupervisorState, vector)

    def _arm_view(self, context, i) -> StateView:
        vector = context.get_discrete_state(self._arm_state[i]).get_value()
        return StateView(ArmState, vector)

    # -- inputs ------------------------------------------------------------

    def _eval(self, context, name) -> np.ndarray:
        return np.asarray(self._in[name].Eval(context), float)

    def _transfer(self, context):
        """``H_CT`` (3x3) if ``target_transfer`` is connected, else None."""
        port = self._in["target_transfer"]
        if not port.HasValue(context):
            return None
        return np.asarray(port.Eval(context), float).reshape(3, 3)

    def read_frame(self, context) -> Frame:
        """Every input of this update."""
        arms = self._arms
        p_ClT = np.array([self._eval(context, f"{a}_p_ClT") for a in arms])
        return Frame(
            t=context.get_time(),
            corners_left=self._eval(context, "box_corners_left").reshape(4, 2),
            corners_right=self._eval(context, "box_corners_right").reshape(
                4, 2
            ),
            box_valid=tuple(
                bool(self._eval(context, f"box_valid_{s}")[0] > 0.5)
                for s in SIDES
            ),
            markers=np.array(
                [self._eval(context, f"{a}_marker_pixel") for a in arms]
            ),
            markers_valid=tuple(
                bool(self._eval(context, f"{a}_marker_valid")[0] > 0.5)
                for a in arms
            ),
            p_ClT=p_ClT,
            polar_state=self._eval(context, "polar_state"),
            object_velocity=self._eval(context, "object_velocity"),
            object_frame=self._eval(context, "object_frame"),
            tool_velocity=np.array(
                [self._eval(context, f"tool_velocity_{s}") for s in SIDES]
            ),
            box_size=self._models.box_size,
            transfer=self._transfer(context),
            transfer_fresh=self._transfer_fresh(context),
            markers_seen=tuple(
                bool(self._eval(context, f"{a}_marker_seen")[0] > 0.5)
                for a in arms
            ),
            bases=self._bases(context, p_ClT),
            clearance=self._clearance(context),
            closing=self._closing(context),
        )

    def _transfer_fresh(self, context) -> bool:
        """Whether ``H_CT`` is the last frame's measurement (True when
        ``fiducials_seen`` is not connected)."""
        port = self._in["fiducials_seen"]
        return not port.HasValue(context) or port.Eval(context)[0] > 0.5

    def _clearance(self, context) -> float:
        """The arms' clearance if ``arms_clearance`` is connected, else
        inf."""
        port = self._in["arms_clearance"]
        if not port.HasValue(context):
            return math.inf
        return float(port.Eval(context)[0])

    def _closing(self, context) -> tuple[float, float]:
        """Each arm's share of the clearance's closing speed if
        ``arms_closing`` is connected, else zeros."""
        port = self._in["arms_closing"]
        if not port.HasValue(context):
            return (0.0, 0.0)
        closing = port.Eval(context)
        return (float(closing[0]), float(closing[1]))

    def _bases(self, context, p_ClT) -> tuple | None:
        """Each arm's estimated base (``reach.arm_base``) from its marker's
        point ``p_ClT[i]``, corrected by the other arm's marker where the
        cell's layout is known (``reach.sheared_bases``), or None unless
        every arm's ``R_ClB`` and ``p_BT`` are connected."""
        ports = [
            self._in[f"{a}_{name}"]
            for a in self._arms
            for name in ("R_ClB", "p_BT")
        ]
        if not all(port.HasValue(context) for port in ports):
            return None
        bases = tuple(
            arm_base(
                p_ClT=p,
                R_ClB=self._eval(context, f"{a}_R_ClB"),
                p_BT=self._eval(context, f"{a}_p_BT"),
            )
            for a, p in zip(self._arms, p_ClT, strict=True)
        )
        if len(self._models.X_WB) != len(bases):
            return bases
        return sheared_bases(bases=bases, X_WB=self._models.X_WB)

    # -- outputs -----------------------------------------------------------

    def _make_segment_calc(self, i):
        """The calc of arm i's segment: a ``DesiredPath`` of this update's
        state and arm state."""

        def calc(context, value):
            value.set_value(
                DesiredPath(
                    state=self._view(context),
                    arm=self._arm_view(context, i),
                    cameras=self._models.cameras,
                )
            )

        return calc

    @staticmethod
    def _make_desired_calc(segment):
        """The calc of an arm's (X_sd, Xdot_sd) from its ``segment`` cache
        entry: its desired point in P2's visual space (eq. 8) and that
        point's velocity, a central difference along the 3-D velocity
        (zero, as the difference gives it, for a point at rest)."""

        def calc(context, output):
            output.SetFromVector(segment.Eval(context).at(context.get_time()))

        return calc

    def _make_tool_calc(self, pusher):
        def calc(context, output):
            for i, arm in enumerate(self._arms):
                if self._arm_view(context, i).pusher == pusher:
                    output.SetFromVector(
                        self._eval(context, f"{arm}_marker_pixel")
                    )
                    return
            output.SetFromVector(np.zeros(2))

        return calc

    def _calc_enable(self, context, output):
        state = self._view(context)
        on = state.enabled and state.phase != Phase.WAIT
        output.SetFromVector([1.0 if on else 0.0])

    # -- the update --------------------------------------------------------

    def _update(self, context, discrete_state):
        state = advance(
            self.read_frame(context), self.get_state(context), self._setup
        )
        discrete_state.get_mutable_vector(self._global).SetFromVector(
            pack(state)
        )
        for i, arm in zip(self._arm_state, state.arms, strict=True):
            discrete_state.get_mutable_vector(i).SetFromVector(pack(arm))
        return EventStatus.Succeeded()
