"""A fixed run of one ``AdaptiveVisualTorqueController`` (``dut``) over a
few hundred ticks, for checking that a faster tick computes the same.

``run_ticks`` builds the controller on the parking controllers' own plant
(the iiwa14 with its tool, ``MakeArmControlPlant``), creates its default
context, runs the initialization event and then ``NUM_TICKS`` periodic
updates, with the inputs fixed before each tick to a scripted trajectory:
smooth joint motions around several postures (one of them the singular
straight-up arm, where J^# is damped), new camera frames every 20 ticks
(one of them a jump), the measurement lost and found again, a moving
desired point and J_img changing between segments. It returns the torque
at every tick and the full discrete state every ``STATE_EVERY`` ticks.

    python tests/control/tick_trajectory.py --write

writes them to ``data/tick_reference.npz`` (made with the tick before
issue 13's speed-ups, commit c131d2f); ``test_tick_equivalence`` compares
the current code with it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from push_servo.control.adaptive_controller import (
    AdaptiveGains,
    AdaptiveVisualTorqueController,
)
from push_servo.scene.builder import MakeArmControlPlant
from push_servo.scene.scenario import ArmConfig

NUM_TICKS = 400
STATE_EVERY = 10
REFERENCE = Path(__file__).parent / "data" / "tick_reference.npz"

# Centre postures of the four 100-tick segments: the tool pointing down,
# a random one, near the singular straight-up arm (s_min of J below the
# damping threshold), and a bent elbow.
_POSTURES = np.array(
    [
        [0.0, 0.5, 0.0, -1.14, 0.0, 1.5, 0.0],
        [0.4, 0.7, -0.3, -1.5, 0.2, 1.1, 0.5],
        [0.05, 0.02, -0.03, 0.01, 0.04, -0.02, 0.0],
        [-0.6, 0.9, 0.4, -0.7, -0.5, 1.3, -0.4],
    ]
)


def _inputs(k: int, h: float, rng_values: dict) -> dict:
    """The inputs at tick k (time k h)."""
    t = k * h
    segment = min(k // 100, len(_POSTURES) - 1)
    amplitude = rng_values["amplitude"][segment]
    omega = rng_values["omega"][segment]
    phase = rng_values["phase"][segment]
    q = _POSTURES[segment] + amplitude * np.sin(omega * t + phase)
    v = amplitude * omega * np.cos(omega * t + phase)
    frame = k // 20  # a new camera frame every 20 ticks (25 Hz)
    t_frame = frame * 20 * h
    X_s = np.array([320.0, 240.0, 400.0]) + 30.0 * np.array(
        [np.sin(2.0 * t_frame), np.cos(1.5 * t_frame), np.sin(t_frame)]
    )
    X_s = X_s + rng_values["pixel_noise"][frame]
    if frame == 12:
        X_s = X_s + np.array([25.0, 0.0, -15.0])  # a jump: the head moved
    valid = not (150 <= k < 175 or 330 <= k < 338)
    X_sd = np.array([330.0, 235.0, 395.0]) + np.array([20.0, -10.0, 5.0]) * t
    Xdot_sd = np.array([20.0, -10.0, 5.0]) + 5.0 * np.sin(3.0 * t)
    J_img = rng_values["J_img"][segment]
    return dict(q=q, v=v, X_s=X_s, valid=valid, X_sd=X_sd, Xdot_sd=Xdot_sd,
                J_img=J_img)  # fmt: skip


def _fix(dut, context, inputs: dict) -> None:
    state = np.concatenate([inputs["q"], inputs["v"]])
    dut.GetInputPort("arm_state").FixValue(context, state)
    dut.GetInputPort("X_s").FixValue(context, inputs["X_s"])
    dut.GetInputPort("X_s_valid").FixValue(context, [float(inputs["valid"])])
    dut.GetInputPort("X_sd").FixValue(context, inputs["X_sd"])
    dut.GetInputPort("Xdot_sd").FixValue(context, inputs["Xdot_sd"])
    dut.GetInputPort("J_img").FixValue(context, inputs["J_img"].ravel())


def run_ticks(
    num_ticks: int = NUM_TICKS, gains: AdaptiveGains | None = None
) -> dict[str, np.ndarray]:
    """Runs ``dut`` (with ``gains``, default ``AdaptiveGains()``) over the
    scripted inputs; returns ``tau`` (per tick), ``theta_hat`` and
    ``tracking`` (every ``STATE_EVERY`` ticks and at the end)."""
    config = ArmConfig()
    plant = MakeArmControlPlant(arm_config=config)
    instance = plant.GetModelInstanceByName(config.name)
    dut = AdaptiveVisualTorqueController(
        plant=plant, model_instance=instance, gains=gains
    )
    h = dut.period
    rng = np.random.default_rng(13)
    segments = len(_POSTURES)
    rng_values = {
        "amplitude": rng.uniform(0.05, 0.3, size=(segments, 7)),
        "omega": rng.uniform(0.5, 4.0, size=(segments, 7)),
        "phase": rng.uniform(0.0, 2 * np.pi, size=(segments, 7)),
        "pixel_noise": rng.normal(scale=0.3, size=(num_ticks // 20 + 1, 3)),
        "J_img": [
            np.diag([900.0, 950.0, 1000.0]) + rng.normal(scale=40, size=(3, 3))
            for _ in range(segments)
        ],
    }
    context = dut.CreateDefaultContext()
    _fix(dut, context, _inputs(0, h, rng_values))
    dut.ExecuteInitializationEvents(context)
    tau, theta, tracking = [], [], []
    tau_port = dut.GetOutputPort("tau")
    for k in range(num_ticks):
        context.SetTime(k * h)
        _fix(dut, context, _inputs(k, h, rng_values))
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        tau.append(tau_port.Eval(context).copy())
        if k % STATE_EVERY == STATE_EVERY - 1 or k == num_ticks - 1:
            theta.append(dut.get_theta_hat(context))
            state = context.get_discrete_state(dut.tracking_state_index())
            tracking.append(state.CopyToVector())
    return {
        "tau": np.array(tau),
        "theta_hat": np.array(theta),
        "tracking": np.array(tracking),
    }


def relative_differences(
    result: dict[str, np.ndarray], reference: dict[str, np.ndarray]
) -> dict[str, float]:
    """Per array, the largest over its entries of max |result - reference|
    over time divided by max |reference| of that entry over time (an entry
    that is always 0 must stay exactly 0)."""
    errors = {}
    for name, ref in reference.items():
        scale = np.abs(ref).max(axis=0)
        difference = np.abs(result[name] - ref).max(axis=0)
        relative = np.where(
            scale > 0.0,
            difference / np.where(scale > 0.0, scale, 1.0),
            np.where(difference > 0, np.inf, 0.0),
        )
        errors[name] = float(relative.max())
    return errors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    result = run_ticks()
    if args.write:
        REFERENCE.parent.mkdir(exist_ok=True)
        np.savez_compressed(REFERENCE, **result)
        print(f"wrote {REFERENCE}")
        return
    with np.load(REFERENCE) as data:
        reference = dict(data)
    for name, error in relative_differences(result, reference).items():
        print(f"{name}: largest relative difference {error:.2e}")


if __name__ == "__main__":
    main()
