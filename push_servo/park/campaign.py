"""The seeded parking campaign of issue 5: random scenarios and verdicts.

``campaign_scenario(seed=...)`` draws one scenario:

- the box starts ``d ~ U[0.10, 0.30]`` m from its goal (the default goal),
  on the arms' side of it (bearing ``U[-20, 20]`` deg from the goal
  towards the arms, since pushers can only push away from themselves),
  with a yaw offset ``U[-45, 45]`` deg;
- the stereo head moves by up to 0.1 m (uniform in a ball) and turns by up
  to 5 deg (look-at direction tilted about a random axis, plus a roll of up
  to 5 deg); the focal length is scaled by ``U[0.8, 1.2]``;
- the controller's nominal models are off as configured
  (``ControllerConfig``: 5 % rig, 20 % inertia, 10 deg rotation prior),
  drawn with the scenario's seed.

``failure_reason(report)`` puts a failed episode in one class from what the
report measured (ground truth is allowed here: it is the scorer).
"""

import dataclasses as dc
import math

import numpy as np

from push_servo.scene.scenario import Scenario

OFFSET_M = (0.10, 0.30)
BEARING_DEG = 20.0
YAW_DEG = 45.0
HEAD_SHIFT_M = 0.10
HEAD_TURN_DEG = 5.0
FOCAL_SCALE = (0.8, 1.2)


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
    """One random scenario and the values drawn (see the module note)."""
    rng = np.random.default_rng(seed)
    scenario = dc.replace(base or Scenario(), seed=int(seed))
    gx, gy, gyaw = scenario.box.goal
    d = rng.uniform(*OFFSET_M)
    bearing = math.radians(rng.uniform(-BEARING_DEG, BEARING_DEG))
    dyaw = rng.uniform(-YAW_DEG, YAW_DEG)
    start = [
        gx - d * math.cos(bearing),
        gy - d * math.sin(bearing),
        gyaw + dyaw,
    ]
    scenario.box = dc.replace(scenario.box, start=start)
    head = scenario.stereo_head
    while True:
        shift = rng.uniform(-HEAD_SHIFT_M, HEAD_SHIFT_M, 3)
        if np.linalg.norm(shift) <= HEAD_SHIFT_M:
            break
    position = np.asarray(head.position, float) + shift
    view = np.asarray(head.look_at, float) - head.position
    axis = np.cross(view, rng.normal(size=3))
    axis /= np.linalg.norm(axis)
    turn = math.radians(rng.uniform(0.0, HEAD_TURN_DEG))
    look_at = position + _rotate(view, axis, turn)
    roll = rng.uniform(-HEAD_TURN_DEG, HEAD_TURN_DEG)
    focal = head.focal_px * rng.uniform(*FOCAL_SCALE)
    scenario.stereo_head = dc.replace(
        head,
        position=position.tolist(),
        look_at=look_at.tolist(),
        roll_deg=head.roll_deg + roll,
        focal_px=focal,
    )
    drawn = {
        "seed": int(seed),
        "offset_m": d,
        "bearing_deg": math.degrees(bearing),
        "yaw_offset_deg": dyaw,
        "start": start,
        "head_shift_m": float(np.linalg.norm(shift)),
        "head_turn_deg": math.degrees(turn),
        "head_roll_deg": roll,
        "focal_px": focal,
    }
    return scenario, drawn


def failure_reason(report: dict) -> str | None:
    """Why an episode failed (None if it succeeded), from its report."""
    if report["success"]:
        return None
    contacts = report["contacts"]
    if report["final_phase"] == "WAIT" or report.get("plan_status") == (
        "not seen"
    ):
        return "features lost: the box or a marker never seen in both images"
    if not report.get("planned", True):
        return "unpushable: no feasible push direction (planner refused)"
    if contacts["arm_arm"]["samples"] or contacts["arm_table"]["samples"]:
        return "collision: an arm touched the other arm or the table"
    if contacts["arm_box"]["samples"]:
        return "collision: an arm link hit the box"
    if report["max_box_tilt_deg"] > 5.0:
        return "the box tipped"
    if report["features_lost_s"] > 1.0:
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
