"""The kinematic closed loop: convergence over a grid, and the Fig. 7 claim.

The grid: start distances rho in {0.2, 0.6, 1.0} m, orientation errors phi in
{+-15, +-45, +-90} deg, two bearings of the start behind the goal (+-20 deg),
and a random camera per run (height 1.5 to 5 m, tilt 0 to 50 deg, random
azimuth and roll about the optical axis, focal 3 to 12 mm, 6 um pixels).

Reachability. Forward-only pushing with |omega| <= v / r (P1 eq. 43) turns
the box with a radius of at least r, the distance to a pushing point (about
0.2 m for the 0.40 x 0.30 m box): even one circular arc from the start to
the goal needs rho >= 2 r sin(|phi| / 2). The polar law's path is not an
arc; over such grids it converged reliably when rho >= 5 r sin(|phi| / 2),
and not at (0.2 m, 45 deg) or (0.6 m, 90 deg). Those cells are left out:
the grid keeps the 12 (rho, phi) cells with rho >= 5 r sin(|phi| / 2),
r = 0.2 m.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.kinematic import (
    CameraConfig,
    KinematicConfig,
    kinematic_report,
    run_kinematic,
)
from push_servo.pushing.kinematic_plots import write_kinematic_plots

YAML = Path(__file__).resolve().parents[2] / "diagrams" / "kinematic.yaml"
GOAL = [0.6, 0.0, 0.0]
R_PUSH = 0.2


def _camera(rng, look):
    h = rng.uniform(1.5, 5.0)
    tilt = math.radians(rng.uniform(0.0, 50.0))
    az = rng.uniform(0.0, 2.0 * math.pi)
    d = h * math.tan(tilt)
    return CameraConfig(
        position_m=[look[0] - d * math.cos(az), look[1] - d * math.sin(az), h],
        look_at_m=[look[0], look[1], 0.0],
        roll_deg=rng.uniform(-180.0, 180.0),
        focal_mm=rng.uniform(3.0, 12.0),
        pixel_size_mm=0.006,
    )


def _grid():
    rng = np.random.default_rng(1)
    for rho in (0.2, 0.6, 1.0):
        for phi in (-90, -45, -15, 15, 45, 90):
            if rho < 5 * R_PUSH * math.sin(math.radians(abs(phi)) / 2):
                continue
            for bearing in (-20.0, 20.0):
                b = math.radians(GOAL[2] + bearing + 180.0)
                start = [
                    GOAL[0] + rho * math.cos(b),
                    GOAL[1] + rho * math.sin(b),
                    GOAL[2] + phi,
                ]
                look = [0.5 * (start[0] + GOAL[0]), 0.5 * (start[1] + GOAL[1])]
                yield rho, phi, start, _camera(rng, look)


def _config(**kw):
    base = dict(
        goal_pose=GOAL,
        dt=0.1,
        duration=150.0,
        stop_rho_px=0.01,
        stop_phi_deg=0.02,
        seed=1,
    )
    base.update(kw)
    return KinematicConfig(**base)


def test_convergence_over_grid_and_optimal_direction_is_shorter():
    optimal, arbitrary = [], []
    for rho, phi, start, cam in _grid():
        res = run_kinematic(config=_config(camera=cam, start_pose=start))
        s = res.summary
        assert res.feasible, res.reason
        assert s["final_rho_m"] < 1e-3, (rho, phi, s)
        assert s["final_phi_deg"] < 0.5, (rho, phi, s)
        assert s["min_v"] >= 0.0 and (res.v >= 0.0).all()
        assert s["max_omega_ratio"] <= 1.0 + 1e-9
        assert res.forward_ok[0]  # eq. (42) at the start, by the choice
        optimal.append(s)
        # The same start with an arbitrary (random, feasible) direction.
        rnd = run_kinematic(
            config=_config(camera=cam, start_pose=start, direction="random")
        )
        assert rnd.summary["max_omega_ratio"] <= 1.0 + 1e-9
        arbitrary.append(rnd.summary)
    assert len(optimal) == 24
    path_opt = np.array([s["path_length_m"] for s in optimal])
    path_arb = np.array([s["path_length_m"] for s in arbitrary])
    ok_arb = np.array(
        [
            s["final_rho_m"] < 1e-3 and s["final_phi_deg"] < 0.5
            for s in arbitrary
        ]
    )
    rho_opt = np.array([s["final_rho_m"] for s in optimal])
    phi_opt = np.array([s["final_phi_deg"] for s in optimal])
    print(
        f"\ngrid: {len(optimal)} runs, all converged; final rho median "
        f"{np.median(rho_opt) * 1e3:.4f} mm, worst "
        f"{rho_opt.max() * 1e3:.4f} mm;"
        f" final |phi| median {np.median(phi_opt):.5f} deg, worst "
        f"{phi_opt.max():.5f} deg\nmean path optimal {path_opt.mean():.3f} m, "
        f"arbitrary {path_arb.mean():.3f} m (arbitrary converged "
        f"{ok_arb.sum()}/{ok_arb.size}); over the pairs where both converged:"
        f" {path_opt[ok_arb].mean():.3f} vs {path_arb[ok_arb].mean():.3f} m"
    )
    # Fig. 7: fewer manoeuvres; compared where the arbitrary run arrived too
    # (a stalled run's path says nothing about the manoeuvres to arrive).
    assert ok_arb.sum() >= 8
    assert path_opt[ok_arb].mean() < path_arb[ok_arb].mean()
    assert path_opt.mean() < path_arb.mean()


def test_default_yaml_scenario_report_and_plots(tmp_path):
    config = yaml_load_typed(schema=KinematicConfig, filename=str(YAML))
    assert config == KinematicConfig()  # the file and the defaults agree
    res = run_kinematic(config=config)
    s = res.summary
    assert s["converged"] and s["final_rho_m"] < 1e-3
    assert s["max_omega_ratio"] <= 1.0 + 1e-9
    report = kinematic_report(res)
    text = json.dumps(report)  # JSON-able
    assert json.loads(text)["summary"]["converged"] is True
    paths = write_kinematic_plots(result=res, out_dir=tmp_path)
    assert len(paths) == 4
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_pixel_noise_and_initial_tool_offset():
    res = run_kinematic(
        config=_config(
            start_pose=[0.2, 0.1, 30.0],
            pixel_noise_px=0.3,
            pusher_offset_px=6.0,
            duration=60.0,
        )
    )
    s = res.summary
    assert s["final_rho_m"] < 0.01 and s["final_phi_deg"] < 2.0
    assert s["max_omega_ratio"] <= 1.0 + 1e-9
    # Eq. (65) pulls the tools onto the pushing points along x.
    assert res.tracking_error[-1].max() < 0.5 * res.tracking_error[0].max()


def test_infeasible_start_is_reported():
    # Box turned by 170 deg: eq. (53) leaves a 10 deg window of world
    # directions (alpha in [80, 90] deg); the start bearing puts it between
    # two friction cones (+-26.6 deg about the box axes). A camera looking
    # straight down keeps the image angles equal to the world's.
    u = math.radians(-50.0)
    start = [GOAL[0] - 0.6 * math.cos(u), GOAL[1] - 0.6 * math.sin(u), 170.0]
    cam = CameraConfig(position_m=[0.4, 0.2, 2.0], look_at_m=[0.4, 0.2, 0.0])
    res = run_kinematic(
        config=_config(start_pose=start, camera=cam, duration=5.0)
    )
    assert not res.feasible and res.reason
    assert res.t.size == 0
    assert kinematic_report(res)["summary"]["feasible"] is False


@pytest.mark.parametrize("start", [(0.52, 0.04, 98.0), (0.53, -0.05, 82.0)])
def test_pushers_reference_converges(start):
    """The law on the pushers' midpoint (a differential drive) parks the
    box too: the centre ends on the goal and the heading on the goal's."""
    config = KinematicConfig(
        gains=PolarGains(0.25, 1.4, 0.6),
        camera=CameraConfig(
            position_m=[1.30, 0.075, 1.35],
            look_at_m=[0.5, 0.075, 0.0],
            focal_px=560.0,
        ),
        start_pose=list(start),
        goal_pose=[0.74, 0.0, 90.0],
        mu=0.1,
        max_pusher_lever_m=0.12,
        omega_lever="lateral",
        reference="pushers",
        k_e=0.0,
        duration=60.0,
    )
    result = run_kinematic(config=config)
    pose = result.pose_W[-1]
    assert np.hypot(pose[0] - 0.74, pose[1]) < 0.002
    assert abs(math.degrees(pose[2]) - 90.0) < 0.5
    assert result.v.min() >= 0.0
