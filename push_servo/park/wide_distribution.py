"""The ``wide`` campaign distribution (issue 14): setups users would try.

Which faults an episode has is drawn once per seed; then the setup is
drawn, and redrawn until it passes ``setup_problem``, and its faults'
times and sizes until they keep it passing, and with
``campaign.feasible_only`` until ideal pushers with the arms' reach park
it (``park.ceiling.ideal_episode``; ``drawn["redraws"]`` counts all
redraws, ``setup_redraws`` the setups, ``redrawn`` each by reason, the
ceiling's as "beyond ideal pushers: ..."). What is fair is
``park.fair_setup``'s. The ranges are ``WideRanges``:

- head: ``distance`` from the workspace centre (the midpoint of start and
  goal, on the table), ``elevation`` above the table, ``azimuth`` from the
  table's far end (+x; never behind the arms), ``roll``, a focal length
  with which the workspace spans ``span`` of the image width, a
  ``baseline`` and one of ``resolutions``;
- box: long side ``side``, ``aspect`` (long / short, the short side at
  least ``side[0]``), ``height``, ``mass``, table and fingertip friction
  (the marker sits at the top face's height, so the fingertip, 0.075 m
  below it, is at ``height - 0.075``);
- task: the goal anywhere in ``goal_x`` x ``goal_y`` with any heading, the
  start ``offset`` from it at a bearing within ``bearing`` of the way
  towards the arms, its heading up to ``yaw`` off;
- faults: with probability ``p_head_move`` the head moves once during the
  task (``head_turn`` deg about a random axis, ``head_shift`` m; fiducials
  on), with ``p_zoom`` both cameras zoom by up to ``zoom`` (fiducials on),
  with ``p_hidden`` an occluder hides the view for ``hidden`` s; the
  nominal models' errors are drawn from ``rig_error``, ``inertia_error``
  and ``rotation_prior``.
"""

import copy
import dataclasses as dc
import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RollPitchYaw, RotationMatrix

from push_servo.park.ceiling import ideal_episode
from push_servo.park.fair_setup import HOME_MARKERS, footprint, setup_problem
from push_servo.scene.scenario import (
    CampaignConfig,
    HeadMove,
    OccluderConfig,
    Scenario,
    ZoomStep,
)
from push_servo.scene.stereo_head import (
    stereo_camera_poses,
)


@dc.dataclass(frozen=True)
class WideRanges:
    """The ranges of the ``wide`` distribution (the module note)."""

    distance: tuple = (1.2, 3.0)
    elevation: tuple = (30.0, 80.0)
    azimuth: float = 75.0
    roll: float = 10.0
    span: tuple = (0.4, 0.9)
    baseline: tuple = (0.08, 0.30)
    resolutions: tuple = ((640, 480), (1024, 768))
    side: tuple = (0.25, 0.60)
    aspect: tuple = (1.0, 2.0)
    height: tuple = (0.10, 0.20)
    mass: tuple = (0.5, 5.0)
    mu_table: tuple = (0.2, 0.6)
    mu_fingertip: tuple = (0.3, 0.8)
    goal_x: tuple = (0.40, 0.80)
    goal_y: tuple = (-0.30, 0.30)
    offset: tuple = (0.05, 0.40)
    bearing: float = 90.0
    yaw: float = 90.0
    p_head_move: float = 0.3
    head_turn: tuple = (5.0, 10.0)
    head_shift: tuple = (0.02, 0.05)
    p_zoom: float = 0.2
    zoom: float = 0.3
    p_hidden: float = 0.2
    hidden: tuple = (1.0, 3.0)
    fault_time: tuple = (4.0, 12.0)
    rig_error: tuple = (0.05, 0.10)
    inertia_error: tuple = (0.2, 0.4)
    rotation_prior: float = 20.0


RANGES = WideRanges()
MAX_REDRAWS = 5000


def _unit(rng) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _head(rng, *, scenario, centre, r: WideRanges):
    """The head's pose, lens and rig, looking at ``centre``."""
    distance = rng.uniform(*r.distance)
    elevation = math.radians(rng.uniform(*r.elevation))
    azimuth = math.radians(rng.uniform(-r.azimuth, r.azimuth))
    position = centre + distance * np.array(
        [
            math.cos(elevation) * math.cos(azimuth),
            math.cos(elevation) * math.sin(azimuth),
            math.sin(elevation),
        ]
    )
    width, height = r.resolutions[rng.integers(len(r.resolutions))]
    camera = copy.deepcopy(scenario.stereo_head.camera)  # Drake's type.
    camera.width, camera.height = int(width), int(height)
    head = dc.replace(
        scenario.stereo_head,
        position=position.tolist(),
        look_at=centre.tolist(),
        roll_deg=float(rng.uniform(-r.roll, r.roll)),
        baseline=float(rng.uniform(*r.baseline)),
        camera=camera,
        focal_px=1.0,
    )
    return head, {
        "head_distance_m": distance,
        "head_elevation_deg": math.degrees(elevation),
        "head_azimuth_deg": math.degrees(azimuth),
        "head_roll_deg": head.roll_deg,
        "baseline_m": head.baseline,
        "resolution": [int(width), int(height)],
    }


def _focal_for_span(*, head, points, span: float) -> float:
    """The focal length (px) with which ``points`` span ``span`` of the
    image width (the image u of a point is linear in the focal length
    about the principal point)."""
    X_WL, _ = stereo_camera_poses(config=head)
    R = X_WL.rotation().matrix()
    p_C = (np.asarray(points, float) - X_WL.translation()) @ R
    x = p_C[:, 0] / p_C[:, 2]
    return span * head.camera.width / float(x.max() - x.min())


def _fault_flags(rng, *, r: WideRanges) -> tuple[bool, bool, bool]:
    """Which faults an episode has (head move, zoom, view hidden), drawn
    once per seed so that redraws keep their probabilities."""
    return (
        bool(rng.uniform() < r.p_head_move),
        bool(rng.uniform() < r.p_zoom),
        bool(rng.uniform() < r.p_hidden),
    )


def _faults(rng, *, scenario, r: WideRanges, drawn, flags):
    head = scenario.stereo_head
    moves, zooms = [], []
    fiducials = False
    move, zoom, hidden = flags
    if move:
        turn = rng.uniform(*r.head_turn)
        axis = _unit(rng)
        shift = _unit(rng) * rng.uniform(*r.head_shift)
        # An axis and angle -> roll, pitch, yaw about the head's own axes.
        R = RotationMatrix(AngleAxis(math.radians(turn), axis))
        rpy = np.degrees(RollPitchYaw(R).vector())
        moves.append(
            HeadMove(
                time=float(rng.uniform(*r.fault_time)),
                rotation_deg=rpy.tolist(),
                translation=shift.tolist(),
            )
        )
        fiducials = True
        drawn["head_move_deg"] = turn
        drawn["head_move_m"] = float(np.linalg.norm(shift))
        drawn["head_move_time_s"] = moves[0].time
    if zoom:
        scale = 1.0 + rng.uniform(-r.zoom, r.zoom)
        zooms.append(
            ZoomStep(
                time=float(rng.uniform(*r.fault_time)),
                duration=1.0,
                focal_scale=float(scale),
            )
        )
        fiducials = True
        drawn["zoom_scale"] = scale
    occluder = scenario.occluder
    if hidden:
        start = float(rng.uniform(*r.fault_time))
        length = float(rng.uniform(*r.hidden))
        occluder = OccluderConfig(start=start, stop=start + length)
        drawn["hidden_s"] = length
    scenario.stereo_head = dc.replace(head, moves=moves, zooms=zooms)
    scenario.fiducials = fiducials
    scenario.occluder = occluder


def _draw_once(rng, *, base: Scenario, r: WideRanges):
    scenario = dc.replace(base)
    drawn = {}
    long = rng.uniform(*r.side)
    short_low = max(r.side[0], long / r.aspect[1])
    short = rng.uniform(short_low, long / r.aspect[0])
    size = [long, short] if rng.uniform() < 0.5 else [short, long]
    height = rng.uniform(*r.height)
    goal = [
        rng.uniform(*r.goal_x),
        rng.uniform(*r.goal_y),
        rng.uniform(-180.0, 180.0),
    ]
    offset = rng.uniform(*r.offset)
    bearing = math.radians(rng.uniform(-r.bearing, r.bearing))
    dyaw = rng.uniform(-r.yaw, r.yaw)
    start = [
        goal[0] - offset * math.cos(bearing),
        goal[1] - offset * math.sin(bearing),
        goal[2] + dyaw,
    ]
    scenario.box = dc.replace(
        base.box,
        size=[float(size[0]), float(size[1]), float(height)],
        mass=float(rng.uniform(*r.mass)),
        start=[float(v) for v in start],
        goal=[float(v) for v in goal],
        mu_table=float(rng.uniform(*r.mu_table)),
        mu_fingertip=float(rng.uniform(*r.mu_fingertip)),
    )
    centre = np.r_[0.5 * (np.add(start[:2], goal[:2])), 0.0]
    head, drawn_head = _head(rng, scenario=scenario, centre=centre, r=r)
    span = rng.uniform(*r.span)
    workspace = np.vstack(
        [
            np.column_stack([footprint(size=size, pose=p), np.full(4, height)])
            for p in (start, goal)
        ]
        + [HOME_MARKERS]
    )
    head = dc.replace(
        head,
        focal_px=_focal_for_span(head=head, points=workspace, span=span),
    )
    scenario.stereo_head = head
    scenario.controller = dc.replace(
        base.controller,
        rig_error=float(rng.uniform(*r.rig_error)),
        inertia_error=float(rng.uniform(*r.inertia_error)),
        rotation_prior_error_deg=float(rng.uniform(0.0, r.rotation_prior)),
    )
    drawn.update(
        box_size_m=scenario.box.size,
        box_mass_kg=scenario.box.mass,
        mu_table=scenario.box.mu_table,
        mu_fingertip=scenario.box.mu_fingertip,
        goal=scenario.box.goal,
        start=scenario.box.start,
        offset_m=offset,
        bearing_deg=math.degrees(bearing),
        yaw_offset_deg=dyaw,
        span=span,
        focal_px=head.focal_px,
        rig_error=scenario.controller.rig_error,
        inertia_error=scenario.controller.inertia_error,
        rotation_prior_error_deg=scenario.controller.rotation_prior_error_deg,
        **drawn_head,
    )
    return scenario, drawn


FAULT_TRIES = 50
"""Draws of an episode's faults (their times and sizes) on one setup
before the setup itself is drawn again."""


def draw_wide(
    *, seed: int, base: Scenario, config: CampaignConfig
) -> tuple[Scenario, dict]:
    """The ``wide`` distribution (module note); of ``config`` only
    ``feasible_only`` is read (the ranges are ``RANGES``). Which faults
    the episode has is drawn first, once (so that redraws keep the
    faults' probabilities); each setup that passes without faults then
    gets up to ``FAULT_TRIES`` draws of those faults that keep every view
    fair."""
    rng = np.random.default_rng(seed)
    base = dc.replace(base, seed=int(seed))
    flags = _fault_flags(rng, r=RANGES)
    reasons: dict[str, int] = {}

    def count(problem):
        reasons[problem] = reasons.get(problem, 0) + 1

    for redraws in range(MAX_REDRAWS):
        setup, drawn = _draw_once(rng, base=base, r=RANGES)
        problem = setup_problem(scenario=setup, detect=False)
        if problem:
            count(problem)
            continue
        for _ in range(FAULT_TRIES):
            scenario = dc.replace(setup)
            faults = dict(drawn)
            _faults(rng, scenario=scenario, r=RANGES, drawn=faults, flags=flags)
            problem = setup_problem(scenario=scenario, detect=False)
            if not problem:
                break
            count(f"faults: {problem}")
        if problem:
            continue
        problem = setup_problem(scenario=scenario)
        if problem:
            count(problem)
            continue
        if config.feasible_only:
            ideal = ideal_episode(scenario=scenario)
            if not ideal.parked:
                count(f"beyond ideal pushers: {ideal.kind}")
                continue
            faults.update(ideal_moves=ideal.moves, ideal_turns=ideal.turns)
        faults.update(
            seed=int(seed),
            redraws=sum(reasons.values()),
            setup_redraws=redraws,
            redrawn=reasons,
        )
        return scenario, faults
    raise RuntimeError(
        f"wide: no fair setup in {MAX_REDRAWS} draws for seed {seed}: {reasons}"
    )
