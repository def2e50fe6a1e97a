"""Cheap stand-ins for ``run_episode`` (importable by the pool's workers)."""

import time


def fake_episode(*, seed, scenario_yaml, overrides):
    """A report of the fields the outputs read; ``stamp`` tells runs
    apart."""
    return {
        "seed": seed,
        "drawn": {"seed": seed, "offset_m": 0.1 * seed, "yaw_offset_deg": 1},
        "success": seed % 2 == 1,
        "final_position_error_m": 0.001 * seed,
        "final_yaw_error_deg": 0.1,
        "max_box_tilt_deg": 0.0,
        "time_to_converge_s": 10.0,
        "final_phase": "DONE",
        "plan_status": "planned",
        "plan_prediction": {"converges": True},
        "failure_reason": None if seed % 2 else "slip",
        "sim_time_s": 10.0,
        "realtime_factor": 1.0,
        "episode_wall_time_s": 0.0,
        "stamp": time.time_ns(),
    }


def raising_episode(*, seed, scenario_yaml, overrides):
    """Seed 2 raises; the others are fake reports."""
    if seed == 2:
        raise RuntimeError("episode 2 fell over")
    return fake_episode(
        seed=seed, scenario_yaml=scenario_yaml, overrides=overrides
    )


def slow_episode(*, seed, scenario_yaml, overrides):
    """Seeds 1 and 2 are quick; the others take a minute (to be
    interrupted)."""
    if seed > 2:
        time.sleep(60.0)
    return fake_episode(
        seed=seed, scenario_yaml=scenario_yaml, overrides=overrides
    )
