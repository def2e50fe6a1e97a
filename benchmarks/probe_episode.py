"""One campaign episode, looked into: the controller's logs and, from the
ground truth (the scorer's side), where each fingertip stood against the
box and against its arm's base.

    python benchmarks/probe_episode.py SEED [--set KEY=VALUE ...]
        [--from T] [--every S] [--npz OUT.npz]

The seed draws its scenario as ``push-servo campaign`` does (``--set
campaign.kind=wide`` for the wide one); ``perception.mode`` defaults to
projected here (``--set perception.mode=rendered`` to render). The
episode runs to its end, then a table every ``--every`` s of simulated
time from ``--from``: the phase, the image state (rho px, alpha and phi
deg), the law's ``v`` and ``omega``, and for each arm its fingertip in the
box frame (m; the box's faces at half its size, the fingertip touching a
face at its radius beyond it) and its horizontal distance from its
base's axis (m; the tool-down inverse kinematics works between about
0.45 and 0.82 m). ``--npz`` saves every controller log and the plant
state with their times. Each probe of session 27 (shipped 6165, 6171,
6243; wide 1012) took one such run.
"""

import argparse
import math
import sys

import numpy as np
from pydrake.multibody.tree import FrameIndex

from push_servo.config_io import load_config
from push_servo.park.campaign import campaign_scenario
from push_servo.park.episode import run_park_episode
from push_servo.park.phases import Phase
from push_servo.scene.scenario import Scenario


def fingertip_table(*, built, t, plant_state, start, every):
    """Rows (t, [(p_B tip, reach) per arm]) of the fingertips against the
    box (its body frame) and the arms' bases, from ``start`` every
    ``every`` s."""
    plant = built.scene.plant
    context = plant.CreateDefaultContext()
    box = plant.GetBodyByName("box")
    tips = [
        f
        for f in (
            plant.get_frame(FrameIndex(i)) for i in range(plant.num_frames())
        )
        if f.name() == "fingertip"
    ]
    bases = [np.asarray(a.base_xy_yaw[:2], float) for a in built.scenario.arms]
    rows, next_t = [], start
    for i, ti in enumerate(t):
        if ti + 1e-9 < next_t:
            continue
        next_t = ti + every
        plant.SetPositionsAndVelocities(context, plant_state[:, i])
        X_WB = box.body_frame().CalcPoseInWorld(context)
        row = []
        for tip, base in zip(tips, bases, strict=True):
            p_W = tip.CalcPoseInWorld(context).translation()
            row.append(
                (X_WB.inverse() @ p_W, float(np.hypot(*(p_W[:2] - base))))
            )
        rows.append((ti, i, row))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("seed", type=int)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--from", dest="start", type=float, default=0.0)
    parser.add_argument("--every", type=float, default=1.0)
    parser.add_argument("--npz", default=None)
    args = parser.parse_args()
    base = load_config(
        schema=Scenario,
        overrides=["perception.mode=projected", *args.overrides],
    )
    scenario, drawn = campaign_scenario(seed=args.seed, base=base)
    episode = run_park_episode(scenario=scenario, stream=sys.stderr)
    report = episode.report
    logs = {
        name: log.FindLog(episode.context)
        for name, log in episode.built.logs.items()
    }
    t = logs["phase"].sample_times()
    data = {name: log.data() for name, log in logs.items()}
    if args.npz:
        np.savez(args.npz, t=t, **data)
    print(
        f"seed {args.seed}: {report['outcome']}; "
        f"{1000 * report['final_position_error_m']:.1f} mm, "
        f"{report['final_yaw_error_deg']:.2f} deg at "
        f"{report['sim_time_s']:.2f} s; {report['failure_reason'] or 'parked'}"
    )
    print("phases:", " ".join(f"{t0:g} {n}" for t0, n in report["phase_log"]))
    x, u = data["polar_state"], data["object_velocity"]
    names = [a.name for a in scenario.arms]
    print(
        "    t phase     rho  alpha    phi      v  omega  "
        + "  ".join(f"{n}: tip in box (m), reach (m)" for n in names)
    )
    for ti, i, row in fingertip_table(
        built=episode.built,
        t=t,
        plant_state=data["plant_state"],
        start=args.start,
        every=args.every,
    ):
        tips = "  ".join(
            f"[{p[0]:+.3f} {p[1]:+.3f} {p[2]:+.3f}] {r:.3f}" for p, r in row
        )
        print(
            f"{ti:5.2f} {Phase(int(data['phase'][0, i])).name:8s}"
            f" {x[0, i]:6.2f} {math.degrees(x[1, i]):6.1f}"
            f" {math.degrees(x[2, i]):6.2f} {u[0, i]:6.2f} {u[1, i]:6.3f}  "
            + tips
        )
    print("drawn:", drawn)


if __name__ == "__main__":
    main()
