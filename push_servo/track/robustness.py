"""How large a rotation error the controller tolerates (P2 sec. III-F).

P2 reports that the controller copes with an error of the camera-to-robot
orientation R_ClW "to a certain extent (approx. 20 % error)" and therefore
estimates it online (eq. 15). Here the online estimate is switched off
(``controller.estimate_rotation = false``) and the controller keeps the
rough prior, which is the true R_ClW turned by ``error_deg`` about a random
axis (drawn from the scenario seed). The head does not move, so the error
is the same for the whole run.

Stable (the definition used by the benchmark and the tests): over a run of
``duration`` seconds (8 s by default) with synthetic features,

1. the true task error never exceeds ``DIVERGED_ERROR`` (0.15 m; the run is
   stopped there and counts as diverged),
2. the RMS task error over [2 s, end) is below ``STABLE_RMS`` (20 mm), and
3. the RMS task error over the last second is below ``STABLE_RMS`` (no
   slow divergence).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from push_servo.scene.scenario import DIAGRAMS_DIR, Scenario, load_scenario
from push_servo.track.report import SETTLE_TIME, task_errors, window_stats
from push_servo.track.run import simulate_track

DIVERGED_ERROR = 0.15
STABLE_RMS = 0.020
DEFAULT_DURATION = 8.0


def relative_frobenius_error(*, error_deg: float) -> float:
    """|R_hat - R|_F / |R|_F of a rotation error of ``error_deg``: one way
    to read P2's "20 % error" (20 % is about 14 deg)."""
    theta = np.deg2rad(error_deg)
    return float(2.0 * np.sqrt(2.0) * np.sin(theta / 2.0) / np.sqrt(3.0))


def robustness_scenario(
    *,
    error_deg: float,
    seed: int = 0,
    duration: float = DEFAULT_DURATION,
    base: Scenario | None = None,
) -> Scenario:
    """The track scenario with the estimator off, a prior ``error_deg``
    off, no head moves and synthetic features."""
    if base is None:
        base = load_scenario(filename=DIAGRAMS_DIR / "track.yaml")
    return dc.replace(
        base,
        seed=seed,
        duration=duration,
        track=dc.replace(base.track, synthetic_features=True),
        stereo_head=dc.replace(base.stereo_head, moves=[]),
        controller=dc.replace(
            base.controller,
            estimate_rotation=False,
            rotation_prior_error_deg=float(error_deg),
        ),
    )


@dc.dataclass
class StabilityResult:
    error_deg: float
    seed: int
    stable: bool
    diverged: bool
    simulated: float
    rms_mm: float
    last_second_rms_mm: float
    wall_time: float


def check_stability(
    *,
    error_deg: float,
    seed: int = 0,
    duration: float = DEFAULT_DURATION,
    base: Scenario | None = None,
) -> StabilityResult:
    """Runs one robustness scenario and applies the stability definition."""
    scenario = robustness_scenario(
        error_deg=error_deg, seed=seed, duration=duration, base=base
    )
    run = simulate_track(
        scenario=scenario, progress=False, diverge_error=DIVERGED_ERROR
    )
    t = run.logs.t
    e = np.linalg.norm(task_errors(logs=run.logs), axis=1)
    end = t[-1] + 1e-9
    rms = window_stats(t=t, err=e, start=SETTLE_TIME, stop=end)["rms"]
    last = window_stats(t=t, err=e, start=end - 1.0, stop=end)["rms"]
    rms = np.inf if rms is None or run.diverged else rms
    last = np.inf if last is None or run.diverged else last
    stable = (
        not run.diverged
        and bool(np.isfinite(e).all())
        and rms < STABLE_RMS
        and last < STABLE_RMS
    )
    return StabilityResult(
        error_deg=float(error_deg),
        seed=seed,
        stable=stable,
        diverged=run.diverged,
        simulated=float(run.simulated),
        rms_mm=1e3 * float(rms),
        last_second_rms_mm=1e3 * float(last),
        wall_time=run.wall_time,
    )


def largest_tolerated_error(
    *,
    seed: int = 0,
    low: float = 0.0,
    high: float = 120.0,
    resolution: float = 2.5,
    duration: float = DEFAULT_DURATION,
    on_result=None,
) -> tuple[float, list[StabilityResult]]:
    """Bisection on the rotation error [deg]: the largest stable error
    found, to ``resolution``, assuming ``low`` stable and ``high`` not (both
    are checked first; if ``high`` is stable it is returned)."""
    results = []

    def check(error_deg):
        result = check_stability(
            error_deg=error_deg, seed=seed, duration=duration
        )
        results.append(result)
        if on_result is not None:
            on_result(result)
        return result.stable

    if check(high):
        return high, results
    if low > 0.0 and not check(low):
        return float("nan"), results
    while high - low > resolution:
        mid = 0.5 * (low + high)
        if check(mid):
            low = mid
        else:
            high = mid
    return low, results
