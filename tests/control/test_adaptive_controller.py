"""Unit tests of AdaptiveVisualTorqueController (P2 sec. III), the Drake
way: dut, CreateDefaultContext, FixValue, discrete update, Eval."""

import numpy as np
import pytest
from control_arms import tool_kinematics as _kinematics

from push_servo.control.adaptive_controller import (
    AdaptiveVisualTorqueController,
)
from push_servo.control.adaptive_law import (
    AdaptiveGains,
    damped_pseudo_inverse,
    redundant_joint_reference,
    visual_sliding_reference,
    visual_state_estimate,
)

Q0 = np.array([0.0, 0.5, 0.0, -1.14, 0.0, 1.5, 0.0])  # tool points down
J_IMG = np.array(
    [[900.0, 50.0, 0.0], [-40.0, 950.0, 30.0], [0.0, 20.0, 1000.0]]
)


def _fix_inputs(dut, context, *, q, v, X_s, valid, X_sd, Xdot_sd, J_img=J_IMG):
    dut.GetInputPort("arm_state").FixValue(context, np.concatenate([q, v]))
    dut.GetInputPort("X_s").FixValue(context, X_s)
    dut.GetInputPort("X_s_valid").FixValue(context, [float(valid)])
    dut.GetInputPort("X_sd").FixValue(context, X_sd)
    dut.GetInputPort("Xdot_sd").FixValue(context, Xdot_sd)
    dut.GetInputPort("J_img").FixValue(context, np.asarray(J_img).ravel())


def _tick(dut, context):
    """Runs the periodic discrete update and stores the result."""
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))


@pytest.fixture
def dut(iiwa):
    plant, instance = iiwa
    return AdaptiveVisualTorqueController(plant=plant, model_instance=instance)


def test_ports(dut):
    assert dut.get_name() == "adaptive_visual_torque_controller"
    sizes = {
        "arm_state": 14,
        "X_s": 3,
        "X_s_valid": 1,
        "X_sd": 3,
        "Xdot_sd": 3,
        "J_img": 9,
        "z_des_W": 3,
    }
    assert dut.num_input_ports() == len(sizes)
    for name, size in sizes.items():
        assert dut.GetInputPort(name).size() == size
    assert dut.num_output_ports() == 1
    assert dut.GetOutputPort("tau").size() == 7
    assert dut.period == pytest.approx(0.002)
    np.testing.assert_array_equal(
        dut.effort_limits(), [320, 320, 176, 176, 110, 40, 40]
    )


def test_initialization_gives_gravity_compensation(dut, iiwa):
    plant, instance = iiwa
    context = dut.CreateDefaultContext()
    _fix_inputs(
        dut, context, q=Q0, v=np.zeros(7), X_s=[0, 0, 0], valid=0,
        X_sd=[0, 0, 0], Xdot_sd=[0, 0, 0],
    )  # fmt: skip
    dut.ExecuteInitializationEvents(context)
    g = _kinematics(plant, instance, Q0)[3]
    tau = dut.GetOutputPort("tau").Eval(context)
    np.testing.assert_allclose(tau, g, rtol=1e-10, atol=1e-9)
    assert np.abs(g).max() > 10.0  # a real gravity load


def test_invalid_measurement_holds_still(dut, iiwa):
    """X_s_valid = 0: gravity compensation + damping toward q_hold, no
    integration of the sliding terms."""
    plant, instance = iiwa
    context = dut.CreateDefaultContext()
    # Integrals with a history, to see that they are not integrated.
    tracking = context.get_discrete_state(dut.tracking_state_index())
    values = tracking.CopyToVector()
    values[0:6] = [1.0, -2.0, 3.0, 0.1, 0.2, -0.3]
    tracking.SetFromVector(values)
    theta0 = dut.get_theta_hat(context)

    # At rest: pure gravity compensation of the nominal model.
    _fix_inputs(
        dut, context, q=Q0, v=np.zeros(7), X_s=[1, 2, 3], valid=0,
        X_sd=[10, 20, 30], Xdot_sd=[5, 5, 5],
    )  # fmt: skip
    _tick(dut, context)
    g = _kinematics(plant, instance, Q0)[3]
    np.testing.assert_allclose(
        dut.GetOutputPort("tau").Eval(context), g, rtol=1e-10, atol=1e-9
    )
    after = dut.get_tracking(context)
    np.testing.assert_array_equal(after["int_S"], [1.0, -2.0, 3.0])
    np.testing.assert_array_equal(after["int_tanh"], [0.1, 0.2, -0.3])
    np.testing.assert_array_equal(after["q_hold"], Q0)
    np.testing.assert_array_equal(dut.get_theta_hat(context), theta0)

    # Moved away from q_hold and moving: the hold law (26) with qdot_r =
    # -K_hold (q - q_hold), qddot_r = -K_hold qdot.
    rng = np.random.default_rng(0)
    q = Q0 + rng.uniform(-0.02, 0.02, 7)
    v = rng.uniform(-0.1, 0.1, 7)
    context.SetTime(0.002)
    _fix_inputs(
        dut, context, q=q, v=v, X_s=[1, 2, 3], valid=0,
        X_sd=[10, 20, 30], Xdot_sd=[5, 5, 5],
    )  # fmt: skip
    _tick(dut, context)
    gains = dut.gains
    qdot_r = -gains.K_hold * (q - Q0)
    Y = dut.regressor.calc(q=q, v=v, v_r=qdot_r, vdot_r=-gains.K_hold * v)
    K_d = np.asarray(gains.K_d)
    expected = -K_d * (v - qdot_r) + Y @ theta0
    np.testing.assert_allclose(
        dut.GetOutputPort("tau").Eval(context), expected, rtol=1e-10, atol=1e-9
    )
    after = dut.get_tracking(context)
    np.testing.assert_array_equal(after["int_S"], [1.0, -2.0, 3.0])
    np.testing.assert_array_equal(after["q_hold"], Q0)  # still latched
    # Adaptation keeps running while holding (adapt_while_holding).
    np.testing.assert_allclose(
        dut.get_theta_hat(context),
        theta0 - dut.period * gains.Gamma * (Y.T @ (v - qdot_r)),
        rtol=1e-12,
        atol=1e-15,
    )


def test_hold_without_adaptation(iiwa):
    plant, instance = iiwa
    dut = AdaptiveVisualTorqueController(
        plant=plant,
        model_instance=instance,
        gains=AdaptiveGains(adapt_while_holding=False),
    )
    context = dut.CreateDefaultContext()
    theta0 = dut.get_theta_hat(context)
    _fix_inputs(
        dut, context, q=Q0, v=np.full(7, 0.2), X_s=[1, 2, 3], valid=0,
        X_sd=[10, 20, 30], Xdot_sd=[5, 5, 5],
    )  # fmt: skip
    _tick(dut, context)
    np.testing.assert_array_equal(dut.get_theta_hat(context), theta0)


def _first_valid_tick(dut, iiwa, *, v, X_s, X_sd, Xdot_sd):
    plant, instance = iiwa
    context = dut.CreateDefaultContext()
    theta0 = dut.get_theta_hat(context)
    _fix_inputs(
        dut, context, q=Q0, v=v, X_s=X_s, valid=1, X_sd=X_sd, Xdot_sd=Xdot_sd
    )
    _tick(dut, context)
    return context, theta0


def test_first_valid_tick(dut, iiwa):
    """At t0, S_sd(t0) = S_s(t0): S_sdelta = 0, the integrals stay 0, and
    the reference reproduces the current visual velocity (J qdot_r = J
    qdot); tau and theta_hat follow eq. (26)-(27) with qddot_r = 0."""
    plant, instance = iiwa
    v = np.array([0.1, -0.2, 0.05, 0.1, -0.1, 0.2, 0.0])
    X_s = np.array([300.0, 250.0, 400.0])
    X_sd = np.array([310.0, 245.0, 390.0])
    Xdot_sd = np.array([20.0, -10.0, 5.0])
    context, theta0 = _first_valid_tick(
        dut, iiwa, v=v, X_s=X_s, X_sd=X_sd, Xdot_sd=Xdot_sd
    )
    J, _, _, _ = _kinematics(plant, instance, Q0)
    gains = dut.gains
    s = dut.get_tracking(context)
    np.testing.assert_array_equal(s["int_S"], np.zeros(3))
    np.testing.assert_array_equal(s["int_tanh"], np.zeros(3))
    np.testing.assert_allclose(
        s["S_s0"], J_IMG @ J @ v - Xdot_sd + gains.K_p * (X_s - X_sd)
    )
    qdot_r = s["qdot_r_prev"]
    np.testing.assert_allclose(J @ qdot_r, J @ v, atol=1e-12)
    assert np.abs(qdot_r - v).max() > 1e-3  # the null space differs
    Y = dut.regressor.calc(q=Q0, v=v, v_r=qdot_r, vdot_r=np.zeros(7))
    S_q = v - qdot_r
    expected_tau = -np.asarray(gains.K_d) * S_q + Y @ theta0
    np.testing.assert_allclose(
        dut.GetOutputPort("tau").Eval(context), expected_tau, rtol=1e-10
    )
    np.testing.assert_allclose(
        dut.get_theta_hat(context),
        theta0 - dut.period * gains.Gamma * (Y.T @ S_q),
        rtol=1e-12,
        atol=1e-15,
    )


def test_second_tick_predicts_and_integrates(dut, iiwa):
    """Without a new frame X_s is predicted with J_s qdot; the sliding
    surface and its integrals follow eq. (21)."""
    plant, instance = iiwa
    v = np.array([0.1, -0.2, 0.05, 0.1, -0.1, 0.2, 0.0])
    X_s = np.array([300.0, 250.0, 400.0])
    X_sd = np.array([310.0, 245.0, 390.0])
    Xdot_sd = np.array([20.0, -10.0, 5.0])
    context, _ = _first_valid_tick(
        dut, iiwa, v=v, X_s=X_s, X_sd=X_sd, Xdot_sd=Xdot_sd
    )
    first = dut.get_tracking(context)
    h = dut.period
    gains = dut.gains
    context.SetTime(h)
    X_sd2 = X_sd + h * Xdot_sd
    # Same X_s (no new camera frame), same joint state.
    _fix_inputs(
        dut, context, q=Q0, v=v, X_s=X_s, valid=1, X_sd=X_sd2, Xdot_sd=Xdot_sd
    )
    _tick(dut, context)
    J, _, _, _ = _kinematics(plant, instance, Q0)
    J_s = J_IMG @ J
    s = dut.get_tracking(context)
    X_hat = X_s + h * J_s @ v
    np.testing.assert_allclose(s["X_hat"], X_hat, rtol=1e-12)
    S_s = J_s @ v - Xdot_sd + gains.K_p * (X_hat - X_sd2)
    S_delta = S_s - first["S_s0"] * np.exp(-gains.k * h)
    np.testing.assert_allclose(s["int_S"], h * S_delta, rtol=1e-9)
    np.testing.assert_allclose(
        s["int_tanh"], h * np.tanh(gains.mu * S_delta), rtol=1e-9
    )
    assert np.abs(S_delta).max() > 1.0


def test_torque_saturates(iiwa):
    plant, instance = iiwa
    dut = AdaptiveVisualTorqueController(
        plant=plant,
        model_instance=instance,
        gains=AdaptiveGains(K_d=2000.0),
    )
    v = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
    context, theta0 = _first_valid_tick(
        dut, iiwa, v=v, X_s=[300, 250, 400], X_sd=[300, 250, 400],
        Xdot_sd=[-300, 0, 300],
    )  # fmt: skip
    qdot_r = dut.get_tracking(context)["qdot_r_prev"]
    Y = dut.regressor.calc(q=Q0, v=v, v_r=qdot_r, vdot_r=np.zeros(7))
    raw = -2000.0 * (v - qdot_r) + Y @ theta0
    limits = dut.effort_limits()
    tau = dut.GetOutputPort("tau").Eval(context)
    assert np.any(np.abs(raw) > limits)
    assert np.all(np.abs(tau) <= limits)
    np.testing.assert_allclose(tau, np.clip(raw, -limits, limits), rtol=1e-10)


def test_damped_pseudo_inverse():
    rng = np.random.default_rng(1)
    J = rng.standard_normal((3, 7))
    J_pinv, N = damped_pseudo_inverse(J=J, threshold=0.05, max_damping=0.05)
    np.testing.assert_allclose(J_pinv, np.linalg.pinv(J), atol=1e-12)
    np.testing.assert_allclose(J @ N, np.zeros((3, 7)), atol=1e-12)
    # Singular: finite, bounded by 1 / (2 lambda).
    J[2] = J[1]
    J_pinv, _ = damped_pseudo_inverse(J=J, threshold=0.05, max_damping=0.05)
    assert np.linalg.norm(J_pinv, 2) <= 1.0 / (2 * 0.05) + 1e-9


def _svd_damped_pseudo_inverse(J, threshold, max_damping):
    """The SVD form of damped_pseudo_inverse's docstring (the code before
    issue 13)."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    lam2 = 0.0
    if s[-1] < threshold:
        lam2 = max_damping**2 * (1.0 - (s[-1] / threshold) ** 2)
    J_pinv = (Vt.T * (s / (s**2 + lam2))) @ U.T
    return J_pinv, np.eye(J.shape[1]) - J_pinv @ J


@pytest.mark.parametrize("rows", [1, 2, 3, 4])
def test_damped_pseudo_inverse_is_the_svd_formula(rows):
    """J^T (J J^T + lambda^2 I)^-1 is V diag(s / (s^2 + lambda^2)) U^T:
    well conditioned, damped (s_min << threshold) and at the threshold,
    to rounding amplified by the normal matrix's condition number."""
    rng = np.random.default_rng(rows)
    for trial in range(300):
        U, s, Vt = np.linalg.svd(
            0.5 * rng.standard_normal((rows, 7)), full_matrices=False
        )
        if trial % 3 == 1:
            s[-1] = 10 ** rng.uniform(-6, -1.5)
        elif trial % 3 == 2:
            s[-1] = 0.05 * (1 + rng.uniform(-1e-3, 1e-3))
        J = (U * s) @ Vt
        J_pinv, N = damped_pseudo_inverse(J=J, threshold=0.05, max_damping=0.05)
        expected_pinv, expected_N = _svd_damped_pseudo_inverse(J, 0.05, 0.05)
        scale = np.abs(expected_pinv).max()
        np.testing.assert_allclose(J_pinv, expected_pinv, atol=1e-11 * scale)
        np.testing.assert_allclose(N, expected_N, atol=1e-11)


def test_redundant_joint_reference(iiwa):
    """The task is met exactly; the axis task is met in its null space."""
    plant, instance = iiwa
    gains = AdaptiveGains()
    rng = np.random.default_rng(2)
    q = Q0 + rng.uniform(-0.3, 0.3, 7)
    J, J_w, R_WF, _ = _kinematics(plant, instance, q)
    v_task = np.array([0.05, -0.02, 0.03])
    qdot_r = redundant_joint_reference(
        J=J,
        J_w=J_w,
        R_WF=R_WF,
        q=q,
        q_nominal=Q0,
        v_task=v_task,
        gains=gains,
    )
    np.testing.assert_allclose(J @ qdot_r, v_task, atol=1e-10)
    w_cmd = gains.K_axis * np.cross(R_WF[:, 2], [0, 0, -1])
    np.testing.assert_allclose(
        R_WF[:, :2].T @ (J_w @ qdot_r), R_WF[:, :2].T @ w_cmd, atol=1e-9
    )
    assert np.linalg.norm(w_cmd) > 0.1  # q is tilted: the test means it


def test_visual_sliding_reference_at_start():
    gains = AdaptiveGains()
    dX = np.array([3.0, -2.0, 1.0])
    dXdot = np.array([10.0, 5.0, -4.0])
    Xdot_sd = np.array([1.0, 2.0, 3.0])
    S_s0 = dXdot + gains.K_p * dX
    Xdot_sr, S_delta, int_S, int_tanh = visual_sliding_reference(
        dX=dX, dXdot=dXdot, Xdot_sd=Xdot_sd, S_s0=S_s0, elapsed=0.0,
        int_S=np.zeros(3), int_tanh=np.zeros(3), period=0.002, gains=gains,
    )  # fmt: skip
    np.testing.assert_allclose(S_delta, 0.0)
    np.testing.assert_allclose(Xdot_sr, dXdot + Xdot_sd)  # = Xdot_s
    # Later, with history: eq. (20) term by term.
    int_S0 = np.array([0.5, 0.0, -0.5])
    int_tanh0 = np.array([0.1, -0.1, 0.0])
    Xdot_sr, S_delta, int_S, int_tanh = visual_sliding_reference(
        dX=dX, dXdot=dXdot, Xdot_sd=Xdot_sd, S_s0=S_s0 / 2, elapsed=0.1,
        int_S=int_S0, int_tanh=int_tanh0, period=0.002, gains=gains,
    )  # fmt: skip
    S_sd = S_s0 / 2 * np.exp(-gains.k * 0.1)
    np.testing.assert_allclose(S_delta, S_s0 - S_sd)
    np.testing.assert_allclose(int_S, int_S0 + 0.002 * S_delta)
    np.testing.assert_allclose(
        int_tanh, int_tanh0 + 0.002 * np.tanh(gains.mu * S_delta)
    )
    np.testing.assert_allclose(
        Xdot_sr,
        Xdot_sd - gains.K_p * dX + S_sd - gains.K_1 * int_S
        - gains.K_2 * int_tanh,
    )  # fmt: skip


def test_visual_state_estimate():
    X_hat = np.array([100.0, 200.0, 300.0])
    bias = np.array([1.0, 0.0, -1.0])
    Js_qdot = np.array([50.0, -20.0, 10.0])
    X_pred, b = visual_state_estimate(
        X_s=[0, 0, 0], new_frame=False, X_hat=X_hat, bias=bias,
        J_s_qdot=Js_qdot, frame_interval=0.01, period=0.002, rate=7.5,
    )  # fmt: skip
    np.testing.assert_allclose(X_pred, X_hat + 0.002 * (Js_qdot + bias))
    np.testing.assert_array_equal(b, bias)
    X_s = np.array([101.0, 199.0, 300.5])
    X_new, b = visual_state_estimate(
        X_s=X_s, new_frame=True, X_hat=X_hat, bias=bias,
        J_s_qdot=Js_qdot, frame_interval=0.04, period=0.002, rate=7.5,
    )  # fmt: skip
    np.testing.assert_array_equal(X_new, X_s)
    np.testing.assert_allclose(b, bias + 0.3 * (X_s - X_pred) / 0.04)
    # A fast measurement: the same bandwidth, a smaller gain per sample.
    _, b_fast = visual_state_estimate(
        X_s=X_s, new_frame=True, X_hat=X_hat, bias=bias,
        J_s_qdot=Js_qdot, frame_interval=0.002, period=0.002, rate=7.5,
    )  # fmt: skip
    np.testing.assert_allclose(b_fast, bias + 7.5 * (X_s - X_pred))


def test_the_z_des_input_replaces_the_constructors_axis(iiwa):
    """A tick with the ``z_des_W`` input fixed to an axis gives the torque
    of a controller built with that axis, and not the vertical one's."""
    plant, instance = iiwa
    axis = np.array([0.0, -np.sin(0.3), -np.cos(0.3)])
    built = AdaptiveVisualTorqueController(
        plant=plant, model_instance=instance, z_des_W=axis
    )
    torques = {}
    for name, system, fixed in (
        ("built", built, None),
        ("input", AdaptiveVisualTorqueController(
            plant=plant, model_instance=instance), axis),
        ("vertical", AdaptiveVisualTorqueController(
            plant=plant, model_instance=instance), None),
    ):  # fmt: skip
        context = system.CreateDefaultContext()
        _fix_inputs(
            system, context, q=Q0, v=np.zeros(7), X_s=[300.0, 200.0, 250.0],
            valid=1, X_sd=[310.0, 195.0, 240.0], Xdot_sd=[0.0, 0.0, 0.0],
        )  # fmt: skip
        if fixed is not None:
            system.GetInputPort("z_des_W").FixValue(context, 2.0 * fixed)
        system.ExecuteInitializationEvents(context)
        for _ in range(3):
            _tick(system, context)
        torques[name] = np.array(system.GetOutputPort("tau").Eval(context))
    np.testing.assert_array_equal(torques["input"], torques["built"])
    assert np.abs(torques["vertical"] - torques["built"]).max() > 1e-3
