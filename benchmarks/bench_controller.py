"""The cost of one adaptive torque controller tick, and of its regressor.

    python benchmarks/bench_controller.py [--repeats 2000] [--blocks 7]
        [--revisions REV [REV ...]] [--ticks-only]

Times, in one run, on one arm of the controllers' own plant (the iiwa14
with its tool, ``MakeArmControlPlant``, 94 parameters), each at a new
random state per call as in the closed loop:

- ``ArmRegressor.calc``, the recursive Newton-Euler regressor (Numba),
  and the same at a repeated q;
- ``AutoDiffArmRegressor.calc``, the reference (Drake's AutoDiffXd inverse
  dynamics and bias term), with the largest difference between the two;
- one discrete update of ``AdaptiveVisualTorqueController`` with its inputs
  fixed (regressor, Jacobians, task-priority reference, adaptation law),
  with each regressor, one period after the previous one and from its
  result (before issue 13 every timed tick was the first tick again: the
  same work but for the visual prediction);
- with ``--revisions``, the same tick (Newton-Euler regressor) of the
  controller as of each git revision given and of the working tree, in
  interleaved blocks too (``revisions.load_revision``), to measure what
  each commit bought in one run; ``--ticks-only`` leaves out the
  regressor and AutoDiff rows.

Each figure is the median over ``--blocks`` blocks of ``--repeats`` calls
(a quarter of them for the ticks), the implementations' blocks
interleaved, as wall time and as this process's CPU time. The
controllers run at 500 Hz on two arms, so 1 ms per tick is 1 s of wall
time per simulated second.
"""

import argparse
import time

import numpy as np
from revisions import load_revision, short_name

from push_servo.control.adaptive_controller import (
    AdaptiveVisualTorqueController,
)
from push_servo.control.regressor import ArmRegressor
from push_servo.control.regressor_autodiff import AutoDiffArmRegressor
from push_servo.scene.builder import MakeArmControlPlant
from push_servo.scene.scenario import ArmConfig


def _block_times(fns, *, repeats, blocks):
    """The mean wall and CPU time of one call [s] of each of ``fns``
    (name -> fn(i)) in each block, ``{name: (walls, cpus)}``, their
    blocks interleaved so that a busy machine weighs on all alike (the
    CPU time of this process leaves out the time other processes take
    from it)."""
    times = {name: ([], []) for name in fns}
    for fn in fns.values():
        fn(0)
    for _ in range(blocks):
        for name, fn in fns.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            for i in range(repeats):
                fn(i)
            times[name][0].append((time.perf_counter() - start) / repeats)
            times[name][1].append((time.process_time() - start_cpu) / repeats)
    return times


def _median_times(fns, *, repeats, blocks):
    """Median over the blocks of ``_block_times``, (wall, CPU) [s]."""
    times = _block_times(fns, repeats=repeats, blocks=blocks)
    return {
        name: (float(np.median(wall)), float(np.median(cpu)))
        for name, (wall, cpu) in times.items()
    }


def _controller(plant, instance, regressor, rng, cls=None):
    """A controller (of class ``cls``, default the working tree's) with
    its inputs fixed, its regressor replaced unless None."""
    cls = AdaptiveVisualTorqueController if cls is None else cls
    dut = cls(plant=plant, model_instance=instance)
    if regressor is not None:
        dut._regressor = regressor  # benchmark only: the reference
    context = dut.CreateDefaultContext()
    dut.GetInputPort("X_s").FixValue(context, [320.0, 240.0, 100.0])
    dut.GetInputPort("X_s_valid").FixValue(context, [1.0])
    dut.GetInputPort("X_sd").FixValue(context, [322.0, 241.0, 100.5])
    dut.GetInputPort("Xdot_sd").FixValue(context, [1.0, 0.0, 0.0])
    dut.GetInputPort("J_img").FixValue(
        context, (500.0 * np.eye(3) + rng.normal(size=(3, 3))).ravel()
    )
    return dut, context


def _tick_fn(dut, context, states):
    """fn(i): one discrete update of ``dut`` at the i-th state, one period
    after the previous call, its result kept (so the ticks after the first
    run the tracking path: prediction, integrals, qddot_r)."""
    port = dut.GetInputPort("arm_state")
    state = context.get_discrete_state().Clone()
    calls = [0]

    def tick(i):
        q, v = states[i % len(states), :2]
        calls[0] += 1
        context.SetTime(calls[0] * dut.period)
        port.FixValue(context, np.concatenate([q, v]))
        dut._update(context, state)
        context.SetDiscreteState(state)

    return tick


def _revision_ticks(args) -> dict:
    """The tick of each of ``args.revisions`` and of the working tree."""
    config = ArmConfig()
    plant = MakeArmControlPlant(arm_config=config)
    instance = plant.GetModelInstanceByName(config.name)
    rng = np.random.default_rng(0)
    states = rng.uniform(-1.5, 1.5, size=(64, 4, 7))
    fns = {}
    for revision in [*args.revisions, None]:
        cls = load_revision(revision).AdaptiveVisualTorqueController
        dut, context = _controller(
            plant, instance, None, np.random.default_rng(1), cls=cls
        )
        fns[short_name(revision)] = _tick_fn(dut, context, states)
    times = _block_times(
        fns, repeats=max(1, args.repeats // 4), blocks=args.blocks
    )
    print(
        "controller tick by revision, over the blocks [us]: "
        "median and least wall time, median CPU time; change of the median"
    )
    previous = None
    for name, (wall, cpu) in times.items():
        median = 1e6 * float(np.median(wall))
        change = "" if previous is None else f"{median - previous:+8.1f}"
        print(
            f"{name[:52]:52s} {median:7.1f} {1e6 * min(wall):7.1f} "
            f"{1e6 * float(np.median(cpu)):7.1f} {change}"
        )
        previous = median
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--blocks", type=int, default=7)
    parser.add_argument("--revisions", nargs="+", default=[])
    parser.add_argument("--ticks-only", action="store_true")
    args = parser.parse_args()
    if args.ticks_only:
        _revision_ticks(args)
        return
    config = ArmConfig()
    plant = MakeArmControlPlant(arm_config=config)
    instance = plant.GetModelInstanceByName(config.name)
    numpy_reg = ArmRegressor(plant=plant, model_instance=instance)
    autodiff_reg = AutoDiffArmRegressor(plant=plant, model_instance=instance)
    n = numpy_reg.num_joints
    rng = np.random.default_rng(0)
    states = rng.uniform(-1.5, 1.5, size=(64, 4, n))

    error = 0.0
    for q, v, v_r, vdot_r in states:
        Y = numpy_reg.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
        Y_ad = autodiff_reg.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)
        error = max(error, np.abs(Y - Y_ad).max() / np.abs(Y_ad).max())

    def calc(regressor, same_q=False):
        def fn(i):
            q, v, v_r, vdot_r = states[i % len(states)]
            if same_q:
                q = states[0, 0]
            regressor.calc(q=q, v=v, v_r=v_r, vdot_r=vdot_r)

        return fn

    calcs = _median_times(
        {
            "numpy": calc(numpy_reg),
            "numpy_same_q": calc(numpy_reg, same_q=True),
            "autodiff": calc(autodiff_reg),
        },
        repeats=args.repeats,
        blocks=args.blocks,
    )
    t_numpy, t_numpy_same_q, t_autodiff = (
        calcs[k] for k in ("numpy", "numpy_same_q", "autodiff")
    )

    tick_fns = {}
    for name, regressor in (("numpy", numpy_reg), ("autodiff", autodiff_reg)):
        dut, context = _controller(plant, instance, regressor, rng)
        tick_fns[name] = _tick_fn(dut, context, states)
    ticks = _median_times(
        tick_fns, repeats=max(1, args.repeats // 4), blocks=args.blocks
    )

    print(f"plant: iiwa14 + tool, {numpy_reg.num_parameters} parameters")
    print("                                       wall [us]   CPU [us]")
    rows = [
        ("regressor calc, Newton-Euler", t_numpy),
        ("  same q", t_numpy_same_q),
        ("regressor calc, AutoDiff reference", t_autodiff),
        ("controller tick, Newton-Euler", ticks["numpy"]),
        ("controller tick, AutoDiff", ticks["autodiff"]),
    ]
    for label, (wall, cpu) in rows:
        print(f"{label:36s} {1e6 * wall:10.1f} {1e6 * cpu:10.1f}")
    calc_ratio = np.divide(t_autodiff, t_numpy)
    tick_ratio = np.divide(ticks["autodiff"], ticks["numpy"])
    print(
        f"ratio AutoDiff / Newton-Euler: calc {calc_ratio[0]:.1f} "
        f"(CPU {calc_ratio[1]:.1f}), tick {tick_ratio[0]:.2f} "
        f"(CPU {tick_ratio[1]:.2f})"
    )
    print(f"largest relative difference of Y_r: {error:.1e}")
    for name, (wall, _) in ticks.items():
        print(f"two arms at 500 Hz, {name}: {1e3 * wall:.2f} s per sim. s")
    if args.revisions:
        _revision_ticks(args)


if __name__ == "__main__":
    main()
