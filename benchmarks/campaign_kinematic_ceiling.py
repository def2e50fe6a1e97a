"""What an ideal pusher could do on the campaign's starts.

    python benchmarks/campaign_kinematic_ceiling.py [--episodes 20]

For each campaign seed (``push_servo.park.campaign``), P1's law runs in the
kinematic loop (``pushing.kinematic``: ideal pushers, no contact, the true
head camera) with the park gains (terminal mode included) and planner
friction, for three choices of the forward-only bound: P1's ``||r||``, the
exact lateral lever (the shipped default), and the lateral lever with the
pushing points held within 0.12 m of the motion axis. It counts the starts
parked within 1 cm and 2 deg in 60 s: the ceiling of one forward-only push
from one face, before any contact dynamics. A last row turns each box in
place first, ideally, until it faces the goal (what ``park.turn_to:
facing_goal`` does with the arms), and then pushes with the default bound.
"""

import argparse
import math

import numpy as np

from push_servo.park.campaign import campaign_scenario
from push_servo.park.phases import polar_gains
from push_servo.pushing.kinematic import (
    CameraConfig,
    KinematicConfig,
    run_kinematic,
)

VARIANTS = {
    "P1 bound ||r||": dict(omega_lever="norm"),
    "lateral lever (default)": dict(omega_lever="lateral"),
    "lateral lever, points within 0.12 m": dict(
        omega_lever="lateral", max_pusher_lever_m=0.12
    ),
    "turned to face the goal, lateral lever": dict(
        omega_lever="lateral", face_goal=True
    ),
}


def parks(*, scenario, face_goal=False, **variant) -> bool:
    park, head, box = scenario.park, scenario.stereo_head, scenario.box
    start = list(box.start)
    if face_goal:
        # An ideal turn about the centre: the box's motion axis (its -y at
        # the goal's yaw) points at the goal centre.
        bearing = math.atan2(box.goal[1] - start[1], box.goal[0] - start[0])
        start[2] = box.goal[2] + math.degrees(bearing)
    config = KinematicConfig(
        gains=polar_gains(park),
        camera=CameraConfig(
            position_m=list(head.position),
            look_at_m=list(head.look_at),
            roll_deg=head.roll_deg,
            focal_px=head.focal_px,
        ),
        start_pose=start,
        goal_pose=list(box.goal),
        box_size_m=list(box.size[:2]),
        nominal_box_size_m=list(box.size[:2]),
        mu=park.mu,
        delta_gamma_deg=park.delta_gamma_deg,
        k_e=0.0,
        duration=60.0,
        **variant,
    )
    result = run_kinematic(config=config)
    if not result.feasible or len(result.pose_W) == 0:
        return False
    pose = result.pose_W[-1]
    position = np.hypot(pose[0] - box.goal[0], pose[1] - box.goal[1])
    yaw = math.degrees(pose[2]) - box.goal[2]
    return bool(position < 0.01 and abs(yaw) < 2.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=1)
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    scenarios = [campaign_scenario(seed=s)[0] for s in seeds]
    for name, variant in VARIANTS.items():
        ok = [
            s
            for s, sc in zip(seeds, scenarios, strict=True)
            if parks(scenario=sc, **variant)
        ]
        print(f"{name:38s} {len(ok):2d} / {len(scenarios)}  seeds {ok}")


if __name__ == "__main__":
    main()
