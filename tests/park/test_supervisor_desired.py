"""``PushSupervisor``'s desired points, the Drake way (``dut``,
``CreateDefaultContext``, ``set_state``, ``Eval``): ``<arm>_desired``
holds X_sd, the visual position (P2 eq. 8) of ``motion.desired_point`` at
the context's time, and Xdot_sd, its central difference along the desired
3-D velocity, to the bit, in every phase, moving between updates, also
at rest after a segment's end and with time going back; and zero while
an arm has no desired point."""

import dataclasses

import numpy as np
import pytest
from park_test_helpers import ARMS, Bench

from push_servo.park.motion import desired_point
from push_servo.park.phases import Phase, initial_state
from push_servo.park.supervisor import PushSupervisor
from push_servo.stereo.visual_space import (
    visual_position_from_p_ClQ,
    visual_position_of_point,
)


@pytest.fixture(scope="module")
def bench():
    return Bench()


@pytest.fixture
def dut(bench):
    return PushSupervisor(
        arms=ARMS,
        models=bench.models,
        config=bench.scenario.park,
        period=0.04,
        offset=0.002,
    )


def _desired(dut, context, arm):
    """(X_sd, Xdot_sd) of ``arm`` in ``context``."""
    value = dut.GetOutputPort(f"{arm}_desired").Eval(context)
    return value[:3], value[3:]


def _state(phase, enabled, rng):
    state = initial_state()
    state.phase = phase
    state.enabled = enabled
    state.t_last = 1.0
    state.clock = 0.7
    for arm in state.arms:
        arm.p0 = np.array([0.05, 0.02, 0.9]) + 0.05 * rng.normal(size=3)
        arm.p1 = arm.p0 + 0.05 * rng.normal(size=3)
        arm.t0 = 0.5
        arm.T = 1.0
        arm.pd = arm.p0.copy()
        arm.vd = 0.02 * rng.normal(size=3)
    return state


@pytest.mark.parametrize("enabled", [True, False])
@pytest.mark.parametrize(
    "phase", [Phase.ABOVE, Phase.DOWN, Phase.PUSH, Phase.TURN, Phase.WAIT]
)
def test_desired_points_follow_time(dut, bench, phase, enabled):
    cameras = bench.models.cameras
    rng = np.random.default_rng(int(phase) + 10 * enabled)
    context = dut.CreateDefaultContext()
    state = _state(phase, enabled, rng)
    dut.set_state(context, state)
    for t in np.arange(1.0, 1.04, 0.002):
        context.SetTime(t)
        for i, arm in enumerate(ARMS):
            p, pdot = desired_point(state=state, arm=state.arms[i], t=t)
            h = 1e-4
            expected_X = visual_position_from_p_ClQ(cameras=cameras, p_ClQ=p)
            expected_Xdot = (
                visual_position_from_p_ClQ(cameras=cameras, p_ClQ=p + h * pdot)
                - visual_position_from_p_ClQ(
                    cameras=cameras, p_ClQ=p - h * pdot
                )
            ) / (2 * h)
            X_sd, Xdot_sd = _desired(dut, context, arm)
            np.testing.assert_array_equal(X_sd, expected_X)
            np.testing.assert_array_equal(Xdot_sd, expected_Xdot)


def _expected(cameras, state, i, t):
    """(X_sd, Xdot_sd) of arm i at t, as eq. (8) on arrays gives them."""
    p, pdot = desired_point(state=state, arm=state.arms[i], t=t)
    if not np.all(np.isfinite(p)) or not np.any(p):
        return np.zeros(3), np.zeros(3)
    h = 1e-4
    X = visual_position_from_p_ClQ(cameras=cameras, p_ClQ=p)
    Xdot = (
        visual_position_from_p_ClQ(cameras=cameras, p_ClQ=p + h * pdot)
        - visual_position_from_p_ClQ(cameras=cameras, p_ClQ=p - h * pdot)
    ) / (2 * h)
    return X, Xdot


@pytest.mark.parametrize("rotated", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_desired_points_at_times_in_any_order(bench, seed, rotated):
    """Segments that end inside the update's interval (the point then
    rests at p1, and the first result at rest is kept), time going back
    and forth in one state, the nominal virtual cameras and ones turned
    and rolled (R_VCl not the identity): the same numbers to the bit at
    every time."""
    models = bench.models
    if rotated:
        models = dataclasses.replace(
            models, cameras=_rotated(models.cameras, seed)
        )
    cameras = models.cameras
    dut = PushSupervisor(
        arms=ARMS,
        models=models,
        config=bench.scenario.park,
        period=0.04,
        offset=0.002,
    )
    rng = np.random.default_rng(100 + seed)
    context = dut.CreateDefaultContext()
    phases = [Phase.ABOVE, Phase.DOWN, Phase.PUSH, Phase.TURN, Phase.WAIT]
    for _ in range(10):
        state = _state(phases[rng.integers(len(phases))], True, rng)
        state.enabled = bool(rng.random() < 0.8)
        for arm in state.arms:
            arm.T = float(rng.choice([1e-7, 0.01, 0.3, 1.0]))
            arm.t0 = 0.7 - float(rng.uniform(0.0, 1.0)) * arm.T
        dut.set_state(context, state)
        for t in 1.0 + rng.permutation(np.linspace(0.0, 0.04, 21)):
            context.SetTime(t)
            for i, arm in enumerate(ARMS):
                X_sd, Xdot_sd = _desired(dut, context, arm)
                expected_X, expected_Xdot = _expected(cameras, state, i, t)
                np.testing.assert_array_equal(X_sd, expected_X)
                np.testing.assert_array_equal(Xdot_sd, expected_Xdot)


def test_no_desired_point_gives_zero(dut):
    context = dut.CreateDefaultContext()  # arms' segments all zero
    for arm in ARMS:
        value = dut.GetOutputPort(f"{arm}_desired").Eval(context)
        np.testing.assert_array_equal(value, np.zeros(6))


def test_visual_position_of_point_is_the_vector_form(bench):
    """The torque-rate single-point form equals eq. (8) on arrays, to the
    bit, also with a rolled virtual camera (theta != 0)."""
    rng = np.random.default_rng(3)
    for cameras in (bench.models.cameras, _rolled(bench.models.cameras)):
        for _ in range(2000):
            p = np.array([0.0, 0.0, 0.9]) + 0.3 * rng.normal(size=3)
            np.testing.assert_array_equal(
                visual_position_of_point(cameras=cameras, p_ClQ=p),
                visual_position_from_p_ClQ(cameras=cameras, p_ClQ=p),
            )


def _rolled(cameras):
    return dataclasses.replace(cameras, theta=0.3)


def _rotated(cameras, seed):
    """``cameras`` with V turned by a random rotation and rolled."""
    axis = np.random.default_rng(seed).normal(size=3)
    axis *= 0.4 / np.linalg.norm(axis)
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    R = np.eye(3) + np.sin(0.4) / 0.4 * K
    R += (1 - np.cos(0.4)) / 0.4**2 * K @ K
    return dataclasses.replace(cameras, R_VCl=R @ cameras.R_VCl, theta=0.3)


def test_desired_points_follow_a_new_state_and_rest(dut, bench):
    """The arms' segments are read once per state, so a new state (an
    update) gives new points; a segment that has ended gives its end point
    with Xdot_sd zero, as the central difference does."""
    cameras = bench.models.cameras
    rng = np.random.default_rng(7)
    context = dut.CreateDefaultContext()
    context.SetTime(1.01)
    for _ in range(2):
        state = _state(Phase.ABOVE, True, rng)
        dut.set_state(context, state)
        for i, arm in enumerate(ARMS):
            p, _ = desired_point(state=state, arm=state.arms[i], t=1.01)
            np.testing.assert_array_equal(
                _desired(dut, context, arm)[0],
                visual_position_from_p_ClQ(cameras=cameras, p_ClQ=p),
            )
    state.clock = 2.0  # past t0 + T: at rest at p1
    dut.set_state(context, state)
    for i, arm in enumerate(ARMS):
        X_sd, Xdot_sd = _desired(dut, context, arm)
        np.testing.assert_array_equal(
            X_sd,
            visual_position_from_p_ClQ(cameras=cameras, p_ClQ=state.arms[i].p1),
        )
        np.testing.assert_array_equal(Xdot_sd, np.zeros(3))
