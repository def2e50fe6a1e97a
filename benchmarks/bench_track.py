"""Speed and limits of the P2 tracking run (diagrams/track.yaml).

1. Realtime factor of the default run with both cameras (640x480, 25 Hz)
   and OpenCV, and with synthetic features (the exact projection of the
   true marker); the ratio is from one run each.
2. Time per tick of the adaptive controller's update (500 Hz) and of the
   regressor ``ArmRegressor.calc`` (once per tick), at the final state of
   the default run.
3. The circle speed w at 0.5, 1 and 2 rad/s (P2 uses 10 rad/s): peak joint
   speed / limit per joint (the iiwa14 model's velocity limits; the
   simulation does not enforce them), over the whole run and after the
   2 s start-up, and the task-space error figures. Joint speeds on the
   circle scale with w, so the limits allow about w / (peak / limit).

    python benchmarks/bench_track.py [--synthetic-sweep]
"""

import argparse
import time

import numpy as np

from push_servo.scene.scenario import DIAGRAMS_DIR, load_scenario
from push_servo.track.report import peak_joint_speeds
from push_servo.track.run import simulate_track

OMEGAS = (0.5, 1.0, 2.0)


def run(*, overrides: list[str]):
    scenario = load_scenario(
        filename=DIAGRAMS_DIR / "track.yaml", overrides=overrides
    )
    return simulate_track(scenario=scenario, progress=False)


def time_ticks(*, result, repeats: int = 200) -> tuple[float, float]:
    """(controller update, regressor calc) seconds per call at the final
    state of a run."""
    controller = result.built.controller
    context = controller.GetMyContextFromRoot(result.context)
    state = controller.AllocateDiscreteVariables()
    controller._update(context, state)  # warm up
    start = time.perf_counter()
    for _ in range(repeats):
        controller._update(context, state)
    t_controller = (time.perf_counter() - start) / repeats
    n = controller.regressor.num_joints
    x = controller.get_input_port(0).Eval(context)
    rng = np.random.default_rng(0)
    v_r, vdot_r = rng.normal(size=n), rng.normal(size=n)
    start = time.perf_counter()
    for _ in range(repeats):
        controller.regressor.calc(q=x[:n], v=x[n:], v_r=v_r, vdot_r=vdot_r)
    t_regressor = (time.perf_counter() - start) / repeats
    return t_controller, t_regressor


def print_errors(*, report: dict) -> None:
    after = report["task_after_settle"]
    recoveries = ", ".join(
        "never"
        if c["recovery_time_s"] is None
        else f"{c['recovery_time_s']:.2f} s"
        for c in report["recovery"]["changes"]
    )
    print(
        f"    task RMS/max after 2 s {after['rms_mm']:.2f}/"
        f"{after['max_mm']:.2f} mm; visual RMS "
        f"{report['visual_after_settle']['rms_px']:.2f} px; recovery "
        f"{recoveries}; torque/limit {report['torque']['max_ratio']:.2f}"
    )
    print(
        "    windows: "
        + "  ".join(
            f"[{w['start']:.0f},{w['stop']:.0f}) {w['task_rms_mm']:.1f}/"
            f"{w['task_max_mm']:.1f}"
            for w in report["windows"]
        )
        + " (RMS/max mm)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--synthetic-sweep",
        action="store_true",
        help="run the w sweep with synthetic features (3x faster)",
    )
    args = parser.parse_args()

    real = run(overrides=[])
    synthetic = run(overrides=["track.synthetic_features=true"])
    rtf_real = real.report["realtime_factor"]
    rtf_syn = synthetic.report["realtime_factor"]
    print(f"default track run, {real.simulated:.1f} s simulated:")
    print(
        f"  cameras 640x480 @ 25 Hz + OpenCV: {real.wall_time:6.1f} s wall, "
        f"realtime factor {rtf_real:.2f}"
    )
    print(
        f"  synthetic features:               {synthetic.wall_time:6.1f} s "
        f"wall, realtime factor {rtf_syn:.2f}"
    )
    print(f"  ratio synthetic / cameras: {rtf_syn / rtf_real:.2f}")

    t_controller, t_regressor = time_ticks(result=real)
    period = real.built.controller.period
    print("time per tick (at the final state of the run):")
    print(
        f"  controller update: {1e3 * t_controller:6.3f} ms "
        f"({t_controller / period:.0%} of realtime at {1 / period:.0f} Hz)"
    )
    print(f"  regressor calc:    {1e3 * t_regressor:6.3f} ms")

    print(
        "w sweep ("
        + ("synthetic features" if args.synthetic_sweep else "cameras + OpenCV")
        + "):"
    )
    limits = None
    rows = []
    for omega in OMEGAS:
        if omega == 1.0:
            result = synthetic if args.synthetic_sweep else real
        else:
            over = [f"track.omega={omega}"]
            if args.synthetic_sweep:
                over.append("track.synthetic_features=true")
            result = run(overrides=over)
        speed = result.report["joint_speed"]
        limits = speed["limit_rad_s"]
        steady = peak_joint_speeds(
            v=result.logs.v, t=result.logs.t, limits=limits, start=2.0
        )
        rows.append((omega, speed, steady, result.report))
    print("  velocity limits [rad/s]: " + " ".join(f"{x:.2f}" for x in limits))
    for omega, speed, steady, report in rows:
        print(f"  w = {omega:.1f} rad/s")
        print(
            "    peak |qdot| / limit, whole run: "
            + " ".join(f"{r:.2f}" for r in speed["ratio"])
            + f"  (max {speed['max_ratio']:.2f}, joint "
            f"{speed['worst_joint']})"
        )
        print(
            "    peak |qdot| / limit, t >= 2 s:  "
            + " ".join(f"{r:.2f}" for r in steady["ratio"])
            + f"  (max {steady['max_ratio']:.2f}, joint "
            f"{steady['worst_joint']})"
        )
        print(
            f"    w allowed by the limits ~ w / max ratio = "
            f"{omega / speed['max_ratio']:.2f} (whole run), "
            f"{omega / steady['max_ratio']:.2f} (t >= 2 s) rad/s"
        )
        print_errors(report=report)
    allowed = [o for o, speed, _, _ in rows if speed["max_ratio"] <= 1.0]
    print(
        "fastest w of the sweep within the velocity limits: "
        + (f"{max(allowed):.1f} rad/s" if allowed else "none")
    )


if __name__ == "__main__":
    main()
