"""P1 sec. 3.5: the illustrative scenario on bounds and stability.

Setup from P1: camera f = 6 mm at (-2000, 1000, 2000) mm, orientation
angles (-20, -10, 0) deg, 640 x 640 pixels; object at (-500, 1000, 0) mm
with phi = 45 deg, target at the origin; k_rho = 0.2, k_alpha = 0.7,
k_phi = 0.4. The closed loop is P1 eq. (27): the commanded image speed is
applied as world speed at 1 mm per px (``world_speed_model="fixed"``), the
object can be pushed in any direction (no eq. 59 restriction, no eq. 43
saturation), and the direction is chosen by sec. 4 (eq. 55 on the sampled
image states).

Assumptions (P1 gives neither):
- angle convention: ``R_WC = RollPitchYaw(-20, -10, 0) * R_nadir``, i.e. a
  camera looking straight down (image u along world +X), then rolled by
  -20 deg about world X and pitched by -10 deg about world Y (Drake
  roll-pitch-yaw [160, -10, 0] deg for the Drake camera frame). Of the
  conventions we tried, it reproduces the spread of T_rho best (max/min
  1.10 vs P1's 1.108); it places the object slightly outside a 640 px
  frame, which does not matter to the computation (points project anyway);
- pixel size 9.5 um (f = 632 px), chosen so that T_rho matches P1's
  (0.223, 0.247): the T_rho comparison is therefore a calibration, not a
  prediction.

What we assert: the run converges, Proposition 1's bounds are positive,
condition (26) holds with the measured bounds, and condition (30) does NOT
hold: lambda_max(P) >= 1/(2 k_rho T_rho) for any P solving A^T P + P A = -I
(see ``stability``), so (30) is unsatisfiable; P1's lambda_max(P) = 0.733
is below that bound.
"""

import math

from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.kinematic import (
    CameraConfig,
    KinematicConfig,
    run_kinematic,
)
from push_servo.pushing.stability import (
    check_conditions,
    condition_30_lower_bound,
    lambda_max_p_over_bounds,
    measure_t_bounds,
)

PAPER = {
    "t_rho": (0.223, 0.247),
    "t_alpha": (0.885, 1.070),
    "t_phi": (0.888, 1.043),
    "t_0": (2.546, 5.193),
    "lambda_max_p": 0.733,
}
GAINS = PolarGains(k_rho=0.2, k_alpha=0.7, k_phi=0.4)


def _config():
    return KinematicConfig(
        gains=GAINS,
        camera=CameraConfig(
            position_m=[-2.0, 1.0, 2.0],
            look_at_m=[],
            rpy_deg=[160.0, -10.0, 0.0],
            focal_mm=6.0,
            pixel_size_mm=0.0095,
            width=640,
            height=640,
        ),
        start_pose=[-0.5, 1.0, 45.0],
        goal_pose=[0.0, 0.0, 0.0],
        restrict_to_box_faces=False,
        omega_saturation=False,
        world_speed_model="fixed",
        speed_scale_m_per_px=0.001,
        dt=0.1,
        duration=500.0,
        stop_rho_px=1e-3,
        stop_phi_deg=1e-3,
    )


def test_section_3_5_bounds_and_conditions():
    res = run_kinematic(config=_config())
    assert res.feasible and res.summary["converged"], res.summary
    m = measure_t_bounds(
        x_world=res.x_world,
        x_image=res.x_image,
        length_unit_m=res.length_unit_m,
        gains=GAINS,
        phi_eps=math.radians(0.05),
    )
    b = m.bounds
    lam_run = m.lambda_max_p_max
    lam_box = lambda_max_p_over_bounds(gains=GAINS, bounds=b)
    rows = [
        ("T_rho (min, max)", (b.t_rho_min, b.t_rho_max), PAPER["t_rho"]),
        ("T_alpha", (b.t_alpha_min, b.t_alpha_max), PAPER["t_alpha"]),
        ("T_phi", (b.t_phi_min, b.t_phi_max), PAPER["t_phi"]),
        ("T_0 (rad/mm)", (b.t_0_min, b.t_0_max), PAPER["t_0"]),
    ]
    print("\nP1 sec. 3.5            ours                   P1")
    for name, ours, paper in rows:
        print(f"{name:18s} ({ours[0]:.4g}, {ours[1]:.4g})   {paper}")
    print(
        f"lambda_max(P) along the run {lam_run:.4g}, over the T box "
        f"{lam_box:.4g}; P1 {PAPER['lambda_max_p']}"
    )
    print(
        f"initial x_bar = ({res.x_image[0, 0]:.1f} px, "
        f"{math.degrees(res.x_image[0, 1]):.2f} deg, "
        f"{math.degrees(res.x_image[0, 2]):.2f} deg); "
        f"phi-singular samples: {int(m.phi_singular.sum())}"
    )
    verdict = check_conditions(gains=GAINS, bounds=b, lambda_max_p=lam_run)
    print(f"conditions: {verdict}")

    # Proposition 1: positive, bounded T_rho, T_alpha, T_phi.
    assert 0 < b.t_rho_min <= b.t_rho_max
    assert 0.7 < b.t_alpha_min <= b.t_alpha_max < 1.3
    assert 0.7 < b.t_phi_min <= b.t_phi_max < 1.3
    # The pixel size was chosen for this: a calibration check only.
    assert abs(b.t_rho_min / PAPER["t_rho"][0] - 1) < 0.03
    assert abs(b.t_rho_max / PAPER["t_rho"][1] - 1) < 0.03
    # Theorem 1, condition (26), with the measured bounds.
    assert verdict["26"]["holds"]
    # Theorem 2, condition (30): unsatisfiable (see module docstring).
    bound = condition_30_lower_bound(gains=GAINS, t_rho=b.t_rho_max)
    assert lam_run >= bound * (1 - 1e-9)
    assert not verdict["30"]["holds"]
    assert PAPER["lambda_max_p"] < bound
