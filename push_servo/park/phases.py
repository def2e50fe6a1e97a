"""The supervisor's phases, its typed memory and what it reads per update.

- ``Phase``: the phases in flow order, and ``TRANSITIONS``, the one table
  of the phases each may hand over to (``docs/architecture.md`` draws it).
- ``SupervisorState`` and ``ArmState``: everything the supervisor
  remembers between updates, as dataclasses. Drake keeps them in discrete
  state vectors (so that the supervisor updates together with the other
  discrete systems); ``pack`` and ``unpack`` are the only code that knows
  the vectors' layout, which follows from the dataclass fields.
- ``Frame``: every input, read once per update.
- ``Setup``: what does not change during an episode (the nominal models,
  the configuration, the update period).

The phase steps themselves (``park.steps``) are pure functions
``step(frame, state, setup) -> (state, phase)``.
"""

import dataclasses as dc
import enum
import functools
import math

import numpy as np

from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.plan import PushPlan, no_plan
from push_servo.pushing.polar_state import apply_homography
from push_servo.scene.scenario import ParkConfig
from push_servo.stereo.rig import StereoRig
from push_servo.stereo.visual_space import VirtualCameras


class Phase(enum.IntEnum):
    """The supervisor's phases, in the order an episode visits them."""

    WAIT = 0
    LIFT = 1
    ABOVE = 2
    DOWN = 3
    CONTACT = 4
    TURN = 5
    PUSH = 6
    RETREAT = 7
    DONE = 8
    FAILED = 9


TRANSITIONS: dict[Phase, tuple[Phase, ...]] = {
    # Plan from the image: the first move, or FAILED when no push is
    # feasible or the features are never seen.
    # DONE when a turn left the box parked.
    # RETREAT to where the box was last planned from, when an arm hides it
    # (park.view).
    Phase.WAIT: (
        Phase.LIFT,
        Phase.ABOVE,
        Phase.RETREAT,
        Phase.DONE,
        Phase.FAILED,
    ),
    # A move whose markers stay short of their waypoints is blocked.
    Phase.LIFT: (Phase.ABOVE, Phase.FAILED),
    Phase.ABOVE: (Phase.DOWN, Phase.FAILED),
    Phase.DOWN: (Phase.CONTACT, Phase.FAILED),
    Phase.CONTACT: (Phase.TURN, Phase.PUSH, Phase.FAILED),
    Phase.TURN: (Phase.RETREAT,),
    Phase.PUSH: (Phase.RETREAT,),
    # After a turn, plan the push from the new image (WAIT); after a
    # stalled push that made progress, plan again (WAIT).
    Phase.RETREAT: (Phase.WAIT, Phase.DONE, Phase.FAILED),
    Phase.DONE: (),
    Phase.FAILED: (),
}
"""The phases each phase's step may hand over to (besides staying).
Besides, ``steps.advance`` ends any phase in FAILED when the features stay
lost for longer than ``features_lost_timeout``,
``camera_move.follow_camera_move`` answers a move of the camera from any
phase (FAILED without fiducials, else RETREAT and a new plan), and
``view.regain_view`` backs the arms out of the view of a box they hide
(TURN, PUSH, WAIT -> RETREAT, then a new plan)."""

TERMINAL = (Phase.DONE, Phase.FAILED)


class Outcome(enum.IntEnum):
    """How an episode ended, by the supervisor's own judgement (images
    only; the scorer adds what only ground truth shows)."""

    RUNNING = 0
    PARKED = 1
    NOT_SEEN = 2
    REFUSED = 3
    FEATURES_LOST = 4
    APPROACH_BLOCKED = 5
    PUSH_STALLED = 6
    CAMERA_MOVED = 7
    PUSH_OVERDUE = 8
    REFUSED_AT_GOAL = 9
    REFUSED_AT_GOAL_NOW = 10
    ARMS_TOO_NEAR = 11
    GOAL_LOST = 12
    ARMS_BLOCKED = 13
    NO_PROGRESS = 14
    NEAREST = 15


OUTCOME_TEXT = {
    Outcome.RUNNING: "running",
    Outcome.PARKED: "parked in the image",
    Outcome.NOT_SEEN: (
        "features never seen: the box or a marker not in both images"
    ),
    Outcome.REFUSED: (
        "unpushable: no feasible move (planner refused: no pushable face"
        " looks at the arms, and no turn the arms can make leaves one)"
    ),
    Outcome.REFUSED_AT_GOAL: (
        "unpushable: at the goal's position with the heading off, and no"
        " turn the arms can make parks it (planner refused)"
    ),
    Outcome.REFUSED_AT_GOAL_NOW: (
        "unpushable: at the goal's position with the heading off, after"
        " as many turns in a row as allowed (planner refused)"
    ),
    Outcome.FEATURES_LOST: "features lost: the box or a marker hidden too long",
    Outcome.APPROACH_BLOCKED: (
        "approach blocked: a marker stopped short of its waypoint"
    ),
    Outcome.PUSH_STALLED: "stalled: the push made no progress",
    Outcome.CAMERA_MOVED: "camera moved: goal no longer defined",
    Outcome.PUSH_OVERDUE: (
        "push overdue: too slow to park within its time budget"
    ),
    Outcome.ARMS_TOO_NEAR: (
        "arms too near: the push was ended before the arms met"
    ),
    Outcome.GOAL_LOST: (
        "goal lost: the fiducials not seen since the camera moved"
    ),
    Outcome.ARMS_BLOCKED: (
        "arms blocked: both arms held before they met on their way"
    ),
    Outcome.NO_PROGRESS: (
        "no progress: no move is predicted to bring the box nearer its goal"
    ),
    Outcome.NEAREST: (
        "parked within the task's tolerance in the image, where no move"
        " is left to bring it nearer"
    ),
}
"""One line per outcome, for reports."""
MOVES = (Phase.LIFT, Phase.ABOVE, Phase.DOWN, Phase.CONTACT)
"""Phases that follow a straight minimum-jerk segment (``park.motion``);
nothing touches the box in them."""
TOUCHING = (Phase.TURN, Phase.PUSH)
"""Phases in which the fingertips hold the box."""


def _vector(shape, kind=float):
    size = math.prod(shape)
    return dc.field(
        default_factory=lambda: np.zeros(shape),
        metadata={"shape": shape, "kind": kind, "size": size},
    )


def _scalar(kind=float, default=0.0):
    return dc.field(
        default=kind(default), metadata={"shape": (), "kind": kind, "size": 1}
    )


@dc.dataclass
class ArmState:
    """One arm's memory.

    ``p0``, ``p1``, ``t0``, ``T``: the current straight segment of its
    marker (nominal 3-D, left camera frame) and its start and duration on
    the phase clock. ``pd``, ``vd``: the desired point and velocity in
    ``TURN`` and ``PUSH``. ``pusher``: the pushing point it takes (0 left,
    1 right). ``turn_lead``: the turning part of its lead applied at the
    last update (m). ``point``, ``inward``: its contact point and push
    direction in object coordinates (m). ``view_p``: where its marker
    stood when the current move was planned (the box was then seen in
    both images, ``park.view``); ``seen_p``: its marker's point at the last
    frame that showed both markers (a move of the camera re-expresses
    ``view_p`` from it, ``park.camera_move``). Both nominal 3-D, left
    camera frame, like every point here.
    """

    p0: np.ndarray = _vector((3,))
    p1: np.ndarray = _vector((3,))
    t0: float = _scalar()
    T: float = _scalar()
    pd: np.ndarray = _vector((3,))
    vd: np.ndarray = _vector((3,))
    pusher: int = _scalar(int)
    turn_lead: float = _scalar()
    point: np.ndarray = _vector((2,))
    inward: np.ndarray = _vector((2,))
    view_p: np.ndarray = _vector((3,))
    seen_p: np.ndarray = _vector((3,))


@dc.dataclass
class SupervisorState:
    """The supervisor's memory (the arms' parts are ``ArmState``).

    The phase clock ``clock`` runs only while the features are seen
    (``enabled``); ``t_last`` is the time of the last update. ``plane_n``,
    ``plane_d``: the box's top plane (``park.top_plane``), fitted when
    ``plane_scale`` was the target transfer's zoom. ``plan``: the current
    ``PushPlan`` as its port vector; ``prediction``: the rollout's verdict
    ``[converges, position error (m), yaw error (deg), time (s)]``.

    Push: ``settle`` (s within the tolerances), ``theta_ref`` (the
    commanded image heading), ``G_last`` and ``H_last`` (the box's image
    centre and top-face homography at the last update), ``slip`` (the
    sideways slip summed over the push, m) and ``slip_zoom`` (the zoom
    ``H_last`` was seen with). Stall monitor: ``stall_time`` without
    progress, the best ``rho`` and ``|phi|`` so far, ``stalled`` (and
    ``overdue`` when the push ended by its time budget, ``arms_near`` when
    it ended as the arms came too near each other).
    ``pushes``: pushes planned so far; ``moves``: moves (pushes and
    turns) planned so far; ``move_rho``, ``move_phi``: ``rho`` (px) and
    ``|phi|`` (rad) when the current move was planned (the progress a
    re-plan asks of it).

    Camera moves (``park.camera_move``): ``seen_corners``,
    ``seen_corners_right``, ``seen_markers``, ``seen_transfer`` and
    ``seen_zoom``: the box's left corners, the markers (left) and the
    target transfer (and its zoom) at the last frame that showed the box
    (left) and both markers, and the right corners at the last that showed
    the box in both images (the approach also moves from them while an arm
    hides the box, ``steps.box_as_last_seen``); ``box_seen_last``, whether
    the last frame with both markers showed the box (left);
    ``camera_moves`` seen so far; ``goal_stale`` from one until the target
    transfer is measured in the new view; ``home_markers``: the markers where
    the arms stood at the first plan (their home), in the target image
    (``in_view.home_markers_in_view``); ``replan`` once the retreat after one
    (or out of the box's view) must plan again; ``regaining`` while the
    arms go back to where the box was seen from (``park.view``);
    ``giving_way``: the arm whose segment waits for the other's to end, as
    it closed in on it (``park.give_way``; -1: none).

    The still box (``park.still_box``): ``still_left`` and
    ``still_right``, the mean of the box's corners in each image over the
    last ``still_count`` frames it stood still (0: none yet).

    Watchdogs: ``outcome`` once the episode has ended; ``lost_time``, the
    time since the features were last all seen; ``unseen_time``, since
    both markers were last seen in an image (not only predicted);
    ``blocked_time``, how long a move's markers have stayed short of
    their waypoints;
    ``touch_t0``, the phase clock at contact (when the turn or the push
    began: their time budgets, ``push_phase.over_budget``).

    Turn first: ``turning`` while it is under way, ``turned`` once done,
    ``turns_in_a_row`` since the last push, its ``turn_sense`` (+1 / -1,
    object frame), ``turn_H_plan`` and ``turn_T_plan`` (the top face's
    homography and the target transfer when it was planned),
    ``turn_H_start`` (the homography at its first frame; NaN before),
    ``turn_H0`` and ``turn_T0`` (the homography and the transfer at
    contact), ``turn_angle`` (commanded) and the planned ``turn_target``
    (rad). The box's turn is measured between homographies
    (``box_rotation.turn_since``).
    """

    phase: Phase = _scalar(Phase, Phase.WAIT)
    outcome: Outcome = _scalar(Outcome, Outcome.RUNNING)
    clock: float = _scalar()
    t_last: float = _scalar()
    enabled: bool = _scalar(bool, False)
    plane_n: np.ndarray = _vector((3,))
    plane_d: float = _scalar()
    plane_scale: float = _scalar()
    plan: np.ndarray = _vector((7,))
    prediction: np.ndarray = _vector((4,))
    pushes: int = _scalar(int)
    moves: int = _scalar(int)
    turns_in_a_row: int = _scalar(int)
    move_rho: float = _scalar()
    move_phi: float = _scalar()
    settle: float = _scalar()
    theta_ref: float = _scalar()
    G_last: np.ndarray = _vector((2,))
    H_last: np.ndarray = _vector((3, 3))
    slip: float = _scalar()
    slip_zoom: float = _scalar()
    stall_time: float = _scalar()
    best_rho: float = _scalar(float, math.inf)
    best_phi: float = _scalar(float, math.inf)
    stalled: bool = _scalar(bool, False)
    overdue: bool = _scalar(bool, False)
    arms_near: bool = _scalar(bool, False)
    turning: bool = _scalar(bool, False)
    turned: bool = _scalar(bool, False)
    turn_sense: int = _scalar(int)
    turn_H_plan: np.ndarray = _vector((3, 3))
    turn_T_plan: np.ndarray = _vector((3, 3))
    turn_H_start: np.ndarray = _vector((3, 3))
    turn_H0: np.ndarray = _vector((3, 3))
    turn_T0: np.ndarray = _vector((3, 3))
    turn_angle: float = _scalar()
    turn_target: float = _scalar()
    lost_time: float = _scalar()
    unseen_time: float = _scalar()
    blocked_time: float = _scalar()
    touch_t0: float = _scalar()
    seen_corners: np.ndarray = _vector((4, 2))
    seen_corners_right: np.ndarray = _vector((4, 2))
    seen_markers: np.ndarray = _vector((2, 2))
    seen_transfer: np.ndarray = _vector((3, 3))
    seen_zoom: float = _scalar()
    box_seen_last: bool = _scalar(bool, False)
    still_left: np.ndarray = _vector((4, 2))
    still_right: np.ndarray = _vector((4, 2))
    still_count: int = _scalar(int)
    camera_moves: int = _scalar(int)
    goal_stale: bool = _scalar(bool, False)
    home_markers: np.ndarray = _vector((2, 2))
    replan: bool = _scalar(bool, False)
    regaining: bool = _scalar(bool, False)
    giving_way: int = _scalar(int, -1)
    arms: tuple[ArmState, ...] = dc.field(default=(), metadata={"kind": "arms"})

    def copy(self) -> "SupervisorState":
        return unpack_state(
            vector=pack(self), arms=[pack(a) for a in self.arms]
        )

    def push_plan(self) -> PushPlan | None:
        return PushPlan.from_vector(self.plan)

    def reset_stall(self) -> None:
        self.stall_time = 0.0
        self.best_rho = self.best_phi = math.inf  # nothing measured yet
        self.stalled = self.overdue = self.arms_near = False


def initial_state(*, num_arms: int = 2) -> SupervisorState:
    """The state before the first update (WAIT, no plan)."""
    return SupervisorState(
        plan=no_plan(),
        seen_corners=np.full((4, 2), np.nan),
        seen_corners_right=np.full((4, 2), np.nan),
        seen_markers=np.full((2, 2), np.nan),
        home_markers=np.full((2, 2), np.nan),
        seen_transfer=np.eye(3),
        arms=tuple(ArmState() for _ in range(num_arms)),
    )


@functools.cache
def _layout(cls) -> tuple:
    fields, start = [], 0
    for f in dc.fields(cls):
        if f.metadata.get("kind") == "arms":
            continue
        size = f.metadata["size"]
        fields.append((f.name, start, size, f.metadata))
        start += size
    return tuple(fields), start


def state_size(cls) -> int:
    """The length of ``cls``'s state vector."""
    return _layout(cls)[1]


def pack(obj) -> np.ndarray:
    """The state vector of a ``SupervisorState`` (without its arms) or an
    ``ArmState``."""
    fields, size = _layout(type(obj))
    out = np.empty(size)
    for name, start, n, _ in fields:
        out[start : start + n] = np.ravel(getattr(obj, name))
    return out


def _unpack(cls, vector):
    fields, _ = _layout(cls)
    vector = np.asarray(vector, float)
    values = {}
    for name, start, n, meta in fields:
        shape, kind = meta["shape"], meta["kind"]
        if shape:
            values[name] = vector[start : start + n].reshape(shape).copy()
        elif kind is bool:
            values[name] = bool(vector[start] > 0.5)
        elif kind is float:
            values[name] = float(vector[start])
        else:
            values[name] = kind(int(vector[start]))
    return cls(**values)


@functools.cache
def _index(cls) -> dict:
    fields, _ = _layout(cls)
    return {name: (start, n, meta) for name, start, n, meta in fields}


class StateView:
    """Typed, read-only access to the fields of a state vector without
    unpacking it (for the outputs the torque controllers read at 500 Hz):
    ``StateView(ArmState, vector).pd``. Array fields are views."""

    __slots__ = ("_vector", "_index")

    def __init__(self, cls, vector):
        self._vector = vector
        self._index = _index(cls)

    def __getattr__(self, name):
        start, n, meta = self._index[name]
        shape, kind = meta["shape"], meta["kind"]
        if shape:
            return self._vector[start : start + n].reshape(shape)
        value = self._vector[start]
        if kind is bool:
            return bool(value > 0.5)
        if kind is float:
            return float(value)
        return kind(int(value))


def unpack_arm(vector) -> ArmState:
    return _unpack(ArmState, vector)


def unpack_state(*, vector, arms) -> SupervisorState:
    """A ``SupervisorState`` from its vector and its arms' vectors."""
    state = _unpack(SupervisorState, vector)
    state.arms = tuple(unpack_arm(a) for a in arms)
    return state


@dc.dataclass
class SupervisorModels:
    """What the supervisor is given: nominal models, no calibration."""

    rig: StereoRig
    cameras: VirtualCameras
    target_corners: np.ndarray
    box_size: tuple[float, float]
    marker_above_fingertip: float
    """The marker's height above the fingertip's centre in the nominal
    arm's tool model (m)."""
    push_height: float = 0.0
    """How far above the top plane (nominal m) the markers push, turn and
    retreat (``top_plane.push_height``)."""
    X_WB: tuple = ()
    """Each arm's base on the table (the cell's layout, as
    ``NominalArm.X_WB``), in the supervisor's arm order; empty: unknown
    (the reach test then takes the rotation estimates alone)."""
    image_size: tuple = ()
    """The cameras' image (width, height) in pixels, what they deliver (not
    calibration); empty: unknown (``park.edge_guard`` then does nothing)."""
    marker_radius: float = 0.0
    """The tool marker's radius in the nominal tool model (m; 0: unknown)."""


@dc.dataclass(frozen=True)
class Setup:
    """What the phase steps are given besides the frame and the state."""

    models: SupervisorModels
    config: ParkConfig
    period: float

    @functools.cached_property
    def gains(self) -> PolarGains:
        return polar_gains(self.config)

    @property
    def transit_height(self) -> float:
        """The markers' height above the top plane (nominal m) on the way
        over the box: the fingertips ``clearance`` above it."""
        return self.models.marker_above_fingertip + self.config.clearance


def polar_gains(config: ParkConfig) -> PolarGains:
    """The P1 law's gains of a park configuration."""
    return PolarGains(
        k_rho=config.k_rho,
        k_alpha=config.k_alpha,
        k_phi=config.k_phi,
        terminal_rho=config.terminal_rho_px,
    )


def target_in_view(*, models: SupervisorModels, transfer) -> np.ndarray:
    """The target corners in the current image ``(4, 2)``."""
    corners = np.asarray(models.target_corners, float)
    if transfer is None:
        return corners
    return apply_homography(H=transfer, p=corners.reshape(4, 2))
