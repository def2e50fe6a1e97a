"""The cost of one adaptive torque controller tick, and of its regressor.

    python benchmarks/bench_controller.py [--repeats 2000]

Times, in one run on one arm at random states:

- ``ArmRegressor.calc`` as shipped: one AutoDiff inverse-dynamics pass with
  gravity entered as an applied force, and one bias-term pass;
- the same regressor with gravity as a pass of its own
  (``CalcGravityGeneralizedForces``), as it was before; the two must agree;
- one discrete update of ``AdaptiveVisualTorqueController`` with its inputs
  fixed (regressor, Jacobians, task-priority reference, adaptation law).

The controllers run at 500 Hz on two arms, so 1 ms per tick is 1 s of wall
time per simulated second.
"""

import argparse
import time

import numpy as np
from pydrake.autodiffutils import ExtractGradient
from pydrake.multibody.plant import MultibodyPlant

from push_servo.control.adaptive_controller import (
    AdaptiveVisualTorqueController,
)
from push_servo.control.regressor import ArmRegressor, _to_autodiff
from push_servo.scene.parsing import MakeParser


def _arm():
    plant = MultibodyPlant(0.0)
    (iiwa,) = MakeParser(plant=plant).AddModels(
        url="package://push_servo/iiwa14/iiwa14.sdf"
    )
    plant.WeldFrames(
        plant.world_frame(), plant.GetFrameByName("iiwa_link_0", iiwa)
    )
    plant.Finalize()
    return plant, iiwa


def _three_pass(reg: ArmRegressor, *, q, v, v_r, vdot_r):
    """The rigid columns of Y_r with gravity as a pass of its own."""
    plant, context = reg._ad_plant, reg._ad_context
    plant.SetPositions(context, reg._instance, _to_autodiff(q))
    plant.SetVelocities(context, reg._instance, _to_autodiff(0.5 * (v + v_r)))
    reg._forces.SetZero()
    tau_id = plant.CalcInverseDynamics(
        context, _to_autodiff(reg._full_v(vdot_r)), reg._forces
    )
    tau_g = plant.CalcGravityGeneralizedForces(context)
    plant.SetVelocities(context, reg._instance, _to_autodiff(0.5 * (v - v_r)))
    c_minus = plant.CalcBiasTerm(context)
    return (
        ExtractGradient(tau_id)
        - ExtractGradient(c_minus)
        - ExtractGradient(tau_g)
    )[reg._v_indices]


def _time(fn, repeats):
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()
    plant, iiwa = _arm()
    reg = ArmRegressor(plant=plant, model_instance=iiwa)
    rng = np.random.default_rng(0)
    q, v, v_r, vdot_r = (rng.normal(size=7) for _ in range(4))
    args_ = dict(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
    Y = reg.calc(**args_)
    Y3 = _three_pass(reg, **args_)
    rigid = Y3.shape[1]
    error = np.abs(Y[:, :rigid] - Y3).max() / np.abs(Y3).max()
    t2 = _time(lambda: reg.calc(**args_), args.repeats)
    t3 = _time(lambda: _three_pass(reg, **args_), args.repeats)

    dut = AdaptiveVisualTorqueController(plant=plant, model_instance=iiwa)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("arm_state").FixValue(context, np.concatenate([q, v]))
    dut.GetInputPort("X_s").FixValue(context, [320.0, 240.0, 100.0])
    dut.GetInputPort("X_s_valid").FixValue(context, [1.0])
    dut.GetInputPort("X_sd").FixValue(context, [322.0, 241.0, 100.5])
    dut.GetInputPort("Xdot_sd").FixValue(context, [1.0, 0.0, 0.0])
    dut.GetInputPort("J_img").FixValue(
        context, (500.0 * np.eye(3) + rng.normal(size=(3, 3))).ravel()
    )
    state = context.get_discrete_state().Clone()
    tick = _time(
        lambda: dut._update(context, state),
        args.repeats // 4,
    )
    print(f"regressor, 2 passes (shipped): {1e3 * t2:6.3f} ms")
    print(f"regressor, 3 passes (before):  {1e3 * t3:6.3f} ms")
    print(f"  ratio 3 / 2 passes:          {t3 / t2:6.2f}")
    print(f"  largest relative difference: {error:.1e}")
    print(f"controller tick:               {1e3 * tick:6.3f} ms")
    print(f"  two arms at 500 Hz:          {1e3 * tick:6.2f} s per sim. s")


if __name__ == "__main__":
    main()
