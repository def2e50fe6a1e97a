"""The seeded parking campaign of issue 5: random scenarios and verdicts.

``campaign_scenario(seed=..., base=...)`` draws one scenario from the
distribution ``base.campaign`` names (``CampaignConfig.kind``, one of
``DISTRIBUTIONS``). ``default``, with its default parameters:

- the box starts ``d ~ U[0.10, 0.30]`` m from its goal (the default goal),
  on the arms' side of it (bearing ``U[-20, 20]`` deg from the goal
  towards the arms, since pushers can only push away from themselves),
  with a yaw offset ``U[-45, 45]`` deg;
- the stereo head moves by up to 0.1 m (uniform in a ball) and turns by up
  to 5 deg (look-at direction tilted about a random axis, plus a roll of up
  to 5 deg); the focal length is scaled by ``U[0.8, 1.2]``; the head is
  redrawn (``drawn["redraws"]`` counts it) until the detectors see the box
  top and both markers in both images at t = 0, with the box at its start
  and at its goal (``fair_setup.detection_problem``, as ``wide`` does);
- the controller's nominal models are off as configured
  (``ControllerConfig``: 5 % rig, 20 % inertia, 10 deg rotation prior),
  drawn with the scenario's seed.

``wide`` (issue 14, ``park.wide_distribution``): heads, boxes, goals and
faults over the setups users would try, redrawn until fair.

``failure_reason(report)`` puts a failed episode in one class from what the
report measured (ground truth is allowed here: it is the scorer).
"""

import dataclasses as dc
import math

import numpy as np

from push_servo.park.fair_setup import detection_problem
from push_servo.park.goal_position import TOLERANCE_DEG, TOLERANCE_M
from push_servo.park.phases import OUTCOME_TEXT, Outcome
from push_servo.park.wide_distribution import draw_wide
from push_servo.scene.scenario import CampaignConfig, Scenario

_DEFAULT = CampaignConfig()
OFFSET_M = tuple(_DEFAULT.offset_m)
BEARING_DEG = _DEFAULT.bearing_deg
YAW_DEG = _DEFAULT.yaw_deg
HEAD_SHIFT_M = _DEFAULT.head_shift_m
HEAD_TURN_DEG = _DEFAULT.head_turn_deg
FOCAL_SCALE = tuple(_DEFAULT.focal_scale)
HEAD_REDRAWS = 100
"""Heads drawn for one ``default`` task before giving up."""


def _rotate(v, axis, angle):
    """Rodrigues' rotation of ``v`` about the unit ``axis``."""
    v, axis = np.asarray(v, float), np.asarray(axis, float)
    return (
        v * math.cos(angle)
        + np.cross(axis, v) * math.sin(angle)
        + axis * (axis @ v) * (1.0 - math.cos(angle))
    )


def campaign_scenario(
    *, seed: int, base: Scenario | None = None
) -> tuple[Scenario, dict]:
    """One random scenario and the values drawn, by the distribution
    ``base.campaign.kind`` (see the module note)."""
    base = base or Scenario()
    draw = DISTRIBUTIONS[base.campaign.kind]
    return draw(seed=seed, base=base, config=base.campaign)


def draw_default(
    *, seed: int, base: Scenario, config: CampaignConfig
) -> tuple[Scenario, dict]:
    """The ``default`` distribution (issue 5; see the module note)."""
    rng = np.random.default_rng(seed)
    scenario = dc.replace(base, seed=int(seed))
    gx, gy, gyaw = scenario.box.goal
    d = rng.uniform(*config.offset_m)
    bearing = math.radians(rng.uniform(-config.bearing_deg, config.bearing_deg))
    dyaw = rng.uniform(-config.yaw_deg, config.yaw_deg)
    start = [
        gx - d * math.cos(bearing),
        gy - d * math.sin(bearing),
        gyaw + dyaw,
    ]
    scenario.box = dc.replace(scenario.box, start=start)
    redraws = 0
    while True:
        head, drawn_head = _draw_head(rng, head=base.stereo_head, config=config)
        scenario.stereo_head = head
        problem = detection_problem(scenario=scenario)
        if not problem:
            break
        redraws += 1
        if redraws >= HEAD_REDRAWS:
            raise RuntimeError(
                f"default: no head in {HEAD_REDRAWS} draws for seed {seed} "
                f"sees the box and both markers ({problem})"
            )
    drawn = {
        "seed": int(seed),
        "offset_m": d,
        "bearing_deg": math.degrees(bearing),
        "yaw_offset_deg": dyaw,
        "start": start,
        **drawn_head,
        "redraws": redraws,
    }
    return scenario, drawn


def _draw_head(rng, *, head, config: CampaignConfig):
    """One head of the ``default`` distribution about ``head`` (module
    note): the new head and the values drawn."""
    while True:
        shift = rng.uniform(-config.head_shift_m, config.head_shift_m, 3)
        if np.linalg.norm(shift) <= config.head_shift_m:
            break
    position = np.asarray(head.position, float) + shift
    view = np.asarray(head.look_at, float) - head.position
    axis = np.cross(view, rng.normal(size=3))
    axis /= np.linalg.norm(axis)
    turn = math.radians(rng.uniform(0.0, config.head_turn_deg))
    look_at = position + _rotate(view, axis, turn)
    roll = rng.uniform(-config.head_turn_deg, config.head_turn_deg)
    focal = head.focal_px * rng.uniform(*config.focal_scale)
    new = dc.replace(
        head,
        position=position.tolist(),
        look_at=look_at.tolist(),
        roll_deg=head.roll_deg + roll,
        focal_px=focal,
    )
    return new, {
        "head_shift_m": float(np.linalg.norm(shift)),
        "head_turn_deg": math.degrees(turn),
        "head_roll_deg": roll,
        "focal_px": focal,
    }


# campaign.kind -> draw(seed=, base=, config=) -> (scenario, drawn).
DISTRIBUTIONS = {"default": draw_default, "wide": draw_wide}


SUCCESS_POSITION_M = TOLERANCE_M
SUCCESS_YAW_DEG = TOLERANCE_DEG
SUCCESS_TILT_DEG = 5.0
ARM_CONTACTS = ("arm_arm", "arm_table", "arm_box")
"""A parked episode: the box within 1 cm and 2 deg of its goal, never
tilted by 5 deg or more, and no arm link (or tool, on the table or the
other arm) touched anything it must not (issue 14's acceptance)."""


def parked(*, position, yaw, max_tilt, contacts) -> bool:
    """Whether an episode counts as parked (``SUCCESS_*``)."""
    return bool(
        position < SUCCESS_POSITION_M
        and abs(yaw) < SUCCESS_YAW_DEG
        and max_tilt < SUCCESS_TILT_DEG
        and not any(contacts[k]["samples"] for k in ARM_CONTACTS)
    )


def failure_reason(report: dict) -> str | None:
    """Why an episode failed (None if it succeeded), from its report.

    What only ground truth shows comes first (a collision, a tipped box),
    then the supervisor's own outcome when it ended the episode, a timeout
    when ``max_time`` cut it off, then what the report tells of an episode
    that ended parked in the image but not on the table.
    """
    if report["success"]:
        return None
    contacts = report["contacts"]
    if contacts["arm_arm"]["samples"] or contacts["arm_table"]["samples"]:
        return "collision: an arm touched the other arm or the table"
    if contacts["arm_box"]["samples"]:
        return "collision: an arm link hit the box"
    if report["max_box_tilt_deg"] >= SUCCESS_TILT_DEG:
        return "the box tipped"
    outcome = report.get("outcome")
    if outcome in _SUPERVISOR_FAILURES:
        return outcome
    if outcome == OUTCOME_TEXT[Outcome.NEAREST]:
        return (
            "no progress: within the tolerance in the image, not on the table"
        )
    if report["final_phase"] == "WAIT" or report.get("plan_status") == (
        "not seen"
    ):
        return "features lost: the box or a marker never seen in both images"
    if not report.get("planned", True):
        return "unpushable: no feasible push direction (planner refused)"
    if outcome == OUTCOME_TEXT[Outcome.RUNNING]:
        # Cut off by max_time: no guess from the report (wide feasible
        # seed 1004 read "features lost" for 1.4 s of occlusion, 17 s
        # into a push that was still running at 45 s).
        return f"timeout: still in {report['final_phase']} at the time limit"
    if (
        report["features_lost_s"] > 1.0
        and outcome != OUTCOME_TEXT[Outcome.PUSH_STALLED]
    ):
        # A stall is measured on the phase clock, which stops while the
        # features are lost: a push that stalled did so in view (wide
        # seed 1008 read "features lost" for 1.4 s of loss in a push that
        # stalled at 51 mm).
        return "features lost"
    if report["final_phase"] == "TURN":
        return "turn: the box did not turn in place as commanded"
    prediction = report["plan_prediction"]
    if not prediction["converges"]:
        return "unpushable: the forward-only turn bound (predicted)"
    if report["final_phase"] in ("DONE", "RETREAT"):
        return "slip: parked in the image but not on the table"
    return (
        "slip: the box did not follow the law as the rollout did "
        "(predicted to converge)"
    )


_SUPERVISOR_FAILURES = {
    OUTCOME_TEXT[o]
    for o in (
        Outcome.NOT_SEEN,
        Outcome.REFUSED,
        Outcome.REFUSED_AT_GOAL,
        Outcome.REFUSED_AT_GOAL_NOW,
        Outcome.FEATURES_LOST,
        Outcome.APPROACH_BLOCKED,
        Outcome.CAMERA_MOVED,
        Outcome.PUSH_OVERDUE,
        Outcome.ARMS_TOO_NEAR,
        Outcome.GOAL_LOST,
        Outcome.ARMS_BLOCKED,
        Outcome.NO_PROGRESS,
    )
}
