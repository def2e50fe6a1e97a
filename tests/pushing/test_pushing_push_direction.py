"""P1 sec. 4: eq. (55)-(57), and the restriction to pushable directions."""

import math

import numpy as np
import pytest

from push_servo.pushing.camera_model import PinholeCamera, look_at_rotation
from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.polar_state import apply_homography, canonical_corners
from push_servo.pushing.push_direction import (
    choose_push_direction,
    forward_motion_mask,
    lyapunov_cost,
    minimise_cost_numeric,
    optimal_alpha,
)

SIZE = (0.40, 0.30)
MU = 0.5


def _rot(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s], [s, c]])


def _images(*, tilt_deg, start, goal=(0.0, 0.0, 0.0), height=2.0):
    d = height * math.tan(math.radians(tilt_deg))
    p = np.array([0.2, -d, height])
    R = look_at_rotation(p_WC=p, p_WT=[0.2, 0.0, 0.0])
    cam = PinholeCamera(R_WC=R, p_WC=p, focal_px=800.0)
    H = cam.plane_homography()

    def corners(pose):
        c = canonical_corners(size=SIZE) @ _rot(pose[2]).T + pose[:2]
        return apply_homography(H=H, p=c)

    return corners(np.array(start, float)), corners(np.array(goal, float))


def test_eq_57_is_the_minimiser_of_eq_55():
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(400):
        g = PolarGains(*rng.uniform(0.05, 2.0, 3))
        if g.k_alpha - g.k_phi - g.k_rho <= 0.05:
            continue  # eq. (29) with T = I: otherwise P is not definite
        phi = rng.uniform(-1.5, 1.5)
        rho = rng.uniform(1.0, 300.0)
        a57 = optimal_alpha(phi_bar=phi, gains=g)
        if not forward_motion_mask(x_bar=[rho, a57, phi]):
            continue
        checked += 1
        a_num = minimise_cost_numeric(rho_bar=rho, phi_bar=phi, gains=g)
        # V carries the large alpha-free term p11 rho^2: ~1e-5 resolution.
        assert a_num == pytest.approx(a57, abs=1e-4)
        v57 = lyapunov_cost(x_bar=[rho, a57, phi], gains=g)
        assert v57 <= lyapunov_cost(x_bar=[rho, a57 + 1e-3, phi], gains=g)
    assert checked > 30


def test_unrestricted_choice_is_eq_57_under_an_affine_view():
    g = PolarGains(0.2, 0.7, 0.4)
    c, t = _images(tilt_deg=0.0, start=(-0.8, 0.3, 0.7))
    out = choose_push_direction(corners=c, target_corners=t, gains=g, size=SIZE)
    assert out.feasible and out.pushing is None
    rho, alpha, phi = out.x_bar
    assert alpha == pytest.approx(optimal_alpha(phi_bar=phi, gains=g), abs=1e-5)


def test_box_choice_is_pushable_forward_and_least_cost():
    g = PolarGains(0.2, 1.4, 0.6)
    for tilt, start in (
        (0.0, (-0.8, 0.3, 0.7)),
        (40.0, (-0.6, -0.4, -1.2)),
        (50.0, (-0.9, 0.1, 0.2)),
    ):
        c, t = _images(tilt_deg=tilt, start=start)
        out = choose_push_direction(
            corners=c, target_corners=t, gains=g, size=SIZE, mu=MU
        )
        assert out.feasible, out.reason
        p = out.pushing
        assert p.feasible and p.face_left == p.face_right
        assert abs(p.beta_left) < math.atan(MU)
        assert abs(p.beta_right) < math.atan(MU)
        assert forward_motion_mask(x_bar=out.x_bar)
        ok = out.feasible_mask
        assert ok.sum() < ok.size  # the restriction removed directions
        assert out.cost <= out.candidate_cost[ok].min() + 1e-9


def test_infeasible_is_reported():
    g = PolarGains(0.2, 1.4, 0.6)
    # Box turned by 170 deg: eq. (53) leaves alpha in [80, 90] deg, i.e. a
    # 10 deg window of world directions; the start is placed so that the
    # window falls in the gap between two friction cones (box axes +-45).
    u = math.radians(-50.0)
    start = (-0.6 * math.cos(u), -0.6 * math.sin(u), math.radians(170.0))
    c, t = _images(tilt_deg=20.0, start=start)
    out = choose_push_direction(
        corners=c, target_corners=t, gains=g, size=SIZE, mu=MU
    )
    assert not out.feasible
    assert "forward-motion" in out.reason
    assert math.isnan(out.theta)
    # Nothing reachable.
    c, t = _images(tilt_deg=20.0, start=(-0.6, 0.2, 0.3))
    out = choose_push_direction(
        corners=c,
        target_corners=t,
        gains=g,
        size=SIZE,
        mu=MU,
        reachable=lambda **kw: False,
    )
    assert not out.feasible and "reachable" in out.reason


def test_reachable_predicate_is_respected():
    g = PolarGains(0.2, 1.4, 0.6)
    c, t = _images(tilt_deg=30.0, start=(-0.7, 0.2, 0.4))
    best = choose_push_direction(
        corners=c, target_corners=t, gains=g, size=SIZE, mu=MU
    )
    face = best.pushing.face_left
    seen = []

    def reachable(*, y_obj, p_left, p_right):
        seen.append(1)
        # Forbid pushing the face the optimum uses: its mid-point.
        mid = 0.5 * (p_left + p_right)
        best_mid = 0.5 * (best.pushing.p_left + best.pushing.p_right)
        return (
            np.linalg.norm(mid - best_mid) > 1e-6
            and (np.sign(mid) != np.sign(best_mid)).any()
        )

    other = choose_push_direction(
        corners=c,
        target_corners=t,
        gains=g,
        size=SIZE,
        mu=MU,
        reachable=reachable,
    )
    assert seen
    assert other.feasible and other.pushing.face_left != face
    assert other.cost >= best.cost
