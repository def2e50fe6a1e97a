"""Park the box while the camera zooms, as on P1's Kuka platform.

    python examples/park_with_zoom.py [out.html]

Both cameras of the stereo head zoom in by 15 % during the push (from
t = 10 s to 12 s; ``stereo_head.zooms``), and the controller is not told.
Two things keep it working without calibration:

- P1's goal lives in the target image, taken before the zoom. Four static
  cyan discs on the table (``fiducials: true``) give the map of the target
  image into the current one (``perception.fiducials.TargetTransfer``), so
  the goal is compared with the box in today's pixels.
- P2's 3-D visual space is rebuilt from the nominal stereo model, which
  the zoom makes wrong by 15 %. Under a zoom by k that model divides every
  reconstructed depth by k, so the supervisor re-expresses its stored
  points by the measured k, and the adaptive torque controllers absorb the
  changed image Jacobian.

Measured (one run): rho, alpha and phi stay continuous through the zoom and
the push does not pause. The box parks 4.1 mm from its goal and 0.04 deg
off in heading (before the slip feedback and the terminal heading mode of
``ParkConfig``: 0.4 mm but 4.8 deg off).
"""

import sys

from push_servo.park.episode import run_park_episode
from push_servo.scene.scenario import ZoomStep, load_scenario
from push_servo.simulate import make_meshcat, write_recording


def main() -> None:
    scenario = load_scenario(overrides=["fiducials=true"])
    scenario.stereo_head.zooms = [
        ZoomStep(time=10.0, duration=2.0, focal_scale=1.15)
    ]
    meshcat = make_meshcat() if len(sys.argv) > 1 else None
    episode = run_park_episode(scenario=scenario, meshcat=meshcat)
    report = episode.report
    print(
        f"\nparked: {report['success']}  "
        f"position error {1000 * report['final_position_error_m']:.1f} mm, "
        f"yaw error {report['final_yaw_error_deg']:.2f} deg "
        f"(zoom x1.15 from 10 to 12 s)"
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
