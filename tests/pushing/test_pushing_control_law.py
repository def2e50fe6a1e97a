"""P1 eq. (24)-(25), (42)-(44)."""

import math

import numpy as np
import pytest

from push_servo.pushing.allocation import pushing_point_velocity
from push_servo.pushing.control_law import (
    PolarGains,
    bound_distance,
    forward_motion_conditions,
    polar_control,
    pusher_levers,
    saturated_control,
)


def test_raw_law_is_eq_24_25():
    g = PolarGains(0.3, 1.1, 0.5)
    v, w = polar_control(x_bar=[100.0, 0.2, -0.4], gains=g)
    assert v == pytest.approx(0.3 * 100 * math.cos(0.2))
    assert w == pytest.approx(0.5 * -0.4 - 1.1 * 0.2)


def test_terminal_mode_turns_to_the_goal_heading():
    """Below terminal_rho omega = -k_alpha phi, from twice it P1's law,
    and in between a blend that stays between the two."""
    g = PolarGains(0.3, 1.1, 0.5, terminal_rho=10.0)
    p1 = PolarGains(0.3, 1.1, 0.5)
    alpha, phi = 0.2, -0.1
    for rho in (0.5, 5.0, 10.0):
        v, w = polar_control(x_bar=[rho, alpha, phi], gains=g)
        assert w == pytest.approx(-1.1 * phi)
        assert v == pytest.approx(0.3 * rho * math.cos(alpha))
    for rho in (20.0, 50.0):
        assert polar_control(x_bar=[rho, alpha, phi], gains=g) == (
            pytest.approx(polar_control(x_bar=[rho, alpha, phi], gains=p1))
        )
    previous = None
    for rho in np.linspace(10.0, 20.0, 21):
        w = polar_control(x_bar=[rho, alpha, phi], gains=g)[1]
        w_p1 = polar_control(x_bar=[rho, alpha, phi], gains=p1)[1]
        assert min(w_p1, -1.1 * phi) - 1e-12 <= w <= max(w_p1, -1.1 * phi)
        if previous is not None:  # monotone from one law to the other
            assert w <= previous + 1e-12
        previous = w


def test_v_never_negative_and_omega_bounded():
    rng = np.random.default_rng(0)
    g = PolarGains(0.2, 1.4, 0.6)
    n_sat = 0
    for _ in range(2000):
        x = [
            rng.uniform(0, 300),
            rng.uniform(-math.pi, math.pi),
            rng.uniform(-math.pi, math.pi),
        ]
        r_l, r_r = rng.uniform(10, 200, 2)
        cmd = saturated_control(x_bar=x, gains=g, r_left=r_l, r_right=r_r)
        v_raw, w_raw = polar_control(x_bar=x, gains=g)
        assert cmd.v >= 0.0
        assert cmd.v == pytest.approx(max(v_raw, 0.0))
        r = r_l if w_raw > 0 else r_r
        assert abs(cmd.omega) <= cmd.v / r + 1e-12
        assert cmd.omega_ratio <= 1.0 + 1e-12
        assert np.sign(cmd.omega) in (0.0, np.sign(w_raw))
        if abs(w_raw) <= cmd.v / r:
            assert cmd.omega == w_raw and not cmd.saturated
        else:
            n_sat += 1
            assert cmd.saturated
    assert n_sat > 100


def test_bound_distance_eq_44():
    assert bound_distance(omega=0.1, r_left=1.0, r_right=2.0) == 1.0
    assert bound_distance(omega=-0.1, r_left=1.0, r_right=2.0) == 2.0
    assert bound_distance(omega=0.0, r_left=1.0, r_right=2.0) == math.inf


def test_forward_motion_conditions_eq_42():
    ok = forward_motion_conditions(x_bar=[1.0, 0.5, 1.0])
    assert ok.ok and ok.psi_bar == pytest.approx(0.5)
    bad = forward_motion_conditions(x_bar=[1.0, 0.3, 2.5])
    assert bad.alpha_ok and not bad.psi_ok and not bad.ok
    assert not forward_motion_conditions(x_bar=[1.0, 1.7, 1.7]).alpha_ok


@pytest.mark.parametrize("lever", ["norm", "lateral"])
def test_lateral_lever_is_where_a_pusher_stops(lever):
    """At |omega| = v / r the limiting pusher's speed along y (P1 eq. 5) is
    exactly 0 with the lateral lever, and still positive with ||r||."""
    G = np.array([320.0, 240.0])
    y = np.array([0.3, -0.95])
    y /= np.linalg.norm(y)
    p_img = np.array([[250.0, 330.0], [380.0, 350.0]])
    r_left, r_right = pusher_levers(G=G, y=y, p_img=p_img, lever=lever)
    v = 10.0
    speeds = []
    for omega in (v / r_left, -v / r_right):
        v_points = [
            pushing_point_velocity(v=v, omega=omega, y=y, r=p - G)
            for p in p_img
        ]
        speeds.append(min(vp @ y for vp in v_points))
    if lever == "lateral":
        np.testing.assert_allclose(speeds, 0.0, atol=1e-9)
    else:
        assert min(speeds) > 0.0
