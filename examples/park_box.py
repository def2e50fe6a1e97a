"""Park the box: the main job of push_servo in a dozen lines.

    python examples/park_box.py [out.html]

Loads the default scenario (diagrams/default.yaml), sets where the box
starts, runs one episode (two iiwa arms push the box to its goal, guided by
the uncalibrated stereo head) and prints the scored result. With a file
name it also writes a Meshcat recording to open in a browser.

The start below is the default one, which parks (4.5 mm, 0.09 deg).
(0.54, 0.03, 96) parks too (5.2 mm, 0.25 deg). A start close to the goal
with a large heading error, such as (0.625, 0.02, 117), needs a sharper
turn than one forward-only push allows: the arms turn the box in place
first, then push (README, "The parking campaign").
"""

import dataclasses
import sys

from push_servo.park.episode import run_park_episode
from push_servo.scene.scenario import load_scenario
from push_servo.simulate import make_meshcat, write_recording


def main() -> None:
    scenario = load_scenario()
    # 0.22 m behind the goal, turned by 3 degrees: (x, y, yaw_deg).
    scenario.box = dataclasses.replace(scenario.box, start=[0.52, 0.02, 93.0])
    meshcat = make_meshcat() if len(sys.argv) > 1 else None
    episode = run_park_episode(scenario=scenario, meshcat=meshcat)
    report = episode.report
    print(
        f"\nparked: {report['success']}  "
        f"position error {1000 * report['final_position_error_m']:.1f} mm, "
        f"yaw error {report['final_yaw_error_deg']:.2f} deg, "
        f"{report['sim_time_s']:.1f} s simulated"
    )
    if meshcat is not None:
        path = write_recording(
            meshcat=meshcat,
            visualizer=episode.built.visualizer,
            path=sys.argv[1],
        )
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
