"""Robustness to the camera-to-robot rotation error (P2 sec. III-F: "approx.
20 % error" tolerated), with the online estimate (P2 eq. 15) switched off.

For each seed (the seed draws the axis of the rotation error, and the rig
and inertia errors), a bisection over the error E [deg] finds the largest E
for which tracking is stable (definition in push_servo/track/robustness.py:
8 s with synthetic features, no head moves, never beyond 0.15 m, RMS task
error over [2, 8) s and over the last second below 20 mm). Then the online
estimator's own error in the default scenario (synthetic features, head
moves at 4 and 7 s) is set beside it.

    python benchmarks/bench_track_robustness.py [--seeds 0 1 2]
"""

import argparse
import time

from push_servo.scene.scenario import DIAGRAMS_DIR, load_scenario
from push_servo.track.robustness import (
    largest_tolerated_error,
    relative_frobenius_error,
)
from push_servo.track.run import simulate_track


def print_result(result) -> None:
    status = "stable  " if result.stable else "UNSTABLE"
    if result.diverged:
        status += f" (diverged at {result.simulated:.2f} s)"
    print(
        f"  seed {result.seed}  E = {result.error_deg:6.2f} deg  {status:28s}"
        f"  rms[2,T) {result.rms_mm:7.1f} mm"
        f"  last 1 s {result.last_second_rms_mm:7.1f} mm"
        f"  ({result.wall_time:.1f} s wall)",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--resolution", type=float, default=2.5)
    args = parser.parse_args()
    start = time.perf_counter()
    largest = {}
    for seed in args.seeds:
        print(f"seed {seed}: bisection over E in [0, 120] deg")
        largest[seed], _ = largest_tolerated_error(
            seed=seed, resolution=args.resolution, on_result=print_result
        )
    print("\nlargest tolerated rotation error, estimator off:")
    print("  seed   E_max [deg]   |R_hat - R|_F / |R|_F")
    for seed, e in largest.items():
        print(
            f"  {seed:4d}   {e:11.1f}   "
            f"{100 * relative_frobenius_error(error_deg=e):8.0f} %"
        )
    e_min = min(largest.values())
    print(f"  worst case over the seeds: {e_min:.1f} deg")

    scenario = load_scenario(
        filename=DIAGRAMS_DIR / "track.yaml",
        overrides=["track.synthetic_features=true"],
    )
    run = simulate_track(scenario=scenario, progress=False)
    est = run.report["rotation_estimate"]
    print("\nonline estimator (default scenario, synthetic features):")
    print(
        f"  prior {est['prior_deg']:.1f} deg, first fit at "
        f"{est['first_fit_time']:.2f} s with "
        f"{est['error_at_first_fit_deg']:.1f} deg, max after the first fit "
        f"{est['max_after_first_fit_deg']:.1f}"
        f" deg (< {e_min:.1f} deg tolerated), final {est['final_deg']:.1f} deg"
    )
    print(f"\ntotal wall time {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
