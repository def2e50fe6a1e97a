"""Push a box of another size: the object is a scenario parameter.

    python examples/push_a_smaller_box.py

The box (its geometry, inertia and colour pattern) is generated from
``scenario.box``; the controller is told the nominal size of the top face
(object knowledge, like P1's box dimensions) and nothing else. Here a
0.34 x 0.26 x 0.15 m box of 1.5 kg goes to the default goal (the tools'
markers sit at the top of a 0.15 m box, see models/tools).

Measured (one run): parked, 3.4 mm from the goal and 0.20 deg off in
heading (before the slip feedback and the terminal heading mode of
``ParkConfig``: 7.2 mm and 3.5 deg, outside the 2 deg tolerance).
"""

import dataclasses

from push_servo.park.episode import run_park_episode
from push_servo.scene.scenario import load_scenario


def main() -> None:
    scenario = load_scenario(
        overrides=["box.size=[0.34, 0.26, 0.15]", "box.mass=1.5"]
    )
    # The same as --set on the command line; in Python one can also write:
    scenario.box = dataclasses.replace(scenario.box, start=[0.54, 0.02, 92.0])
    report = run_park_episode(scenario=scenario).report
    print(
        f"\nparked: {report['success']}  "
        f"position error {1000 * report['final_position_error_m']:.1f} mm, "
        f"yaw error {report['final_yaw_error_deg']:.2f} deg, "
        f"pushing points (box frame, m) {report['pushing_points_obj_m']}"
    )


if __name__ == "__main__":
    main()
