"""Closed loop: one simulated iiwa14 (SAP, 1 ms) under the adaptive visual
torque controller, whose nominal model is off by 20 %, with a synthetic
perfect visual space X_s = A p_WT + b sampled at 25 Hz."""

import numpy as np
from control_arms import add_iiwa
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    DiscreteContactApproximation,
    MultibodyPlant,
)
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, ZeroOrderHold

from push_servo.control.adaptive_controller import (
    AdaptiveVisualTorqueController,
)
from push_servo.control.adaptive_law import AdaptiveGains, floor_limited_task
from push_servo.control.regressor import perturb_parameters, true_parameters

P_FT = np.array([0.0, 0.0, 0.225])
A_VISUAL = np.diag([900.0, 1000.0, 1100.0]) @ (
    RotationMatrix(RollPitchYaw(0.3, -0.2, 2.0)).matrix()
)
B_VISUAL = np.array([320.0, 320.0, 240.0])


class _SyntheticVisualSpace(LeafSystem):
    """Test stand-in for the stereo system: X_s = A p_WT + b from the
    simulated plant (ground truth, as the camera would see it)."""

    def __init__(self, plant, instance):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._instance = instance
        self._F = plant.GetFrameByName("iiwa_flange", instance)
        self.DeclareVectorInputPort("state", 14)
        self.DeclareVectorOutputPort("X_s", 3, self._calc)

    def _calc(self, context, output):
        x = self.get_input_port().Eval(context)
        self._plant.SetPositionsAndVelocities(self._context, self._instance, x)
        p_WT = self._plant.CalcPointsPositions(
            self._context, self._F, P_FT, self._plant.world_frame()
        ).ravel()
        output.SetFromVector(A_VISUAL @ p_WT + B_VISUAL)


class _Circle(LeafSystem):
    """Desired tool motion: a horizontal circle, mapped to visual space."""

    def __init__(self, *, center, radius, omega):
        super().__init__()
        self.center = np.asarray(center)
        self.radius = radius
        self.omega = omega
        self.DeclareVectorOutputPort("X_sd", 3, self._calc_X)
        self.DeclareVectorOutputPort("Xdot_sd", 3, self._calc_Xdot)

    def p(self, t):
        wt = self.omega * t
        return self.center + self.radius * np.array([np.cos(wt), np.sin(wt), 0])

    def pdot(self, t):
        wt = self.omega * t
        return self.radius * self.omega * np.array([-np.sin(wt), np.cos(wt), 0])

    def _calc_X(self, context, output):
        output.SetFromVector(A_VISUAL @ self.p(context.get_time()) + B_VISUAL)

    def _calc_Xdot(self, context, output):
        output.SetFromVector(A_VISUAL @ self.pdot(context.get_time()))


def _inverse_kinematics(plant, instance, p_WT, q_guess):
    """Tool point at p_WT, flange z down (Gauss-Newton on the true plant;
    this only sets the initial condition)."""
    context = plant.CreateDefaultContext()
    F = plant.GetFrameByName("iiwa_flange", instance)
    W = plant.world_frame()
    q = q_guess.copy()
    for _ in range(30):
        plant.SetPositions(context, instance, q)
        p = plant.CalcPointsPositions(context, F, P_FT, W).ravel()
        z_F = F.CalcRotationMatrixInWorld(context).matrix()[:, 2]
        J = np.vstack(
            [
                plant.CalcJacobianTranslationalVelocity(
                    context, JacobianWrtVariable.kV, F, P_FT, W, W
                ),
                plant.CalcJacobianAngularVelocity(
                    context, JacobianWrtVariable.kV, F, W, W
                ),
            ]
        )
        e = np.concatenate([p_WT - p, np.cross(z_F, [0, 0, -1])])
        q = q + np.linalg.pinv(J) @ e
    assert np.linalg.norm(e) < 1e-9
    return q


def _run(*, duration, valid, radius, seed=0, height=0.35, gains=None):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.001)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    instance = add_iiwa(plant=plant)
    plant.Finalize()

    # The controller's own nominal plant: same SDF, perturbed inertia.
    nominal = MultibodyPlant(0.0)
    nominal_instance = add_iiwa(plant=nominal)
    nominal.Finalize()
    theta_true = true_parameters(
        plant=plant,
        context=plant.CreateDefaultContext(),
        model_instance=instance,
    )
    theta_nominal = perturb_parameters(
        theta=theta_true, rng=np.random.default_rng(seed), error=0.2
    )
    controller = builder.AddSystem(
        AdaptiveVisualTorqueController(
            plant=nominal,
            model_instance=nominal_instance,
            theta_hat_initial=theta_nominal,
            gains=gains,
        )
    )
    camera = builder.AddSystem(_SyntheticVisualSpace(plant, instance))
    frames = builder.AddSystem(ZeroOrderHold(0.04, 3))  # 25 Hz
    q0 = _inverse_kinematics(
        plant,
        instance,
        np.array([0.6, 0.0, 0.35]),
        np.array([0, 0.6, 0, -1.4, 0, 1.0, 0]),
    )
    circle = builder.AddSystem(
        _Circle(
            center=np.array([0.6 - radius, 0.0, height]),
            radius=radius,
            omega=1.0,
        )
    )
    valid_source = builder.AddSystem(ConstantVectorSource([valid]))
    J_img = builder.AddSystem(ConstantVectorSource(A_VISUAL.ravel()))
    state = plant.get_state_output_port(instance)
    builder.Connect(state, camera.get_input_port())
    builder.Connect(state, controller.GetInputPort("arm_state"))
    builder.Connect(camera.get_output_port(), frames.get_input_port())
    builder.Connect(frames.get_output_port(), controller.GetInputPort("X_s"))
    builder.Connect(
        valid_source.get_output_port(), controller.GetInputPort("X_s_valid")
    )
    builder.Connect(
        circle.GetOutputPort("X_sd"), controller.GetInputPort("X_sd")
    )
    builder.Connect(
        circle.GetOutputPort("Xdot_sd"), controller.GetInputPort("Xdot_sd")
    )
    builder.Connect(J_img.get_output_port(), controller.GetInputPort("J_img"))
    builder.Connect(
        controller.GetOutputPort("tau"),
        plant.get_actuation_input_port(instance),
    )
    diagram = builder.Build()

    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    plant.SetPositions(plant_context, instance, q0)
    # The first frame is the view at the start.
    frames.GetMyMutableContextFromRoot(root).SetDiscreteState(
        camera.get_output_port().Eval(camera.GetMyContextFromRoot(root))
    )
    simulator.Initialize()

    F = plant.GetFrameByName("iiwa_flange", instance)
    times = np.arange(0.02, duration + 1e-9, 0.02)
    errors = []
    tilts = []
    heights = []
    for t in times:
        simulator.AdvanceTo(t)
        p_WT = plant.CalcPointsPositions(
            plant_context, F, P_FT, plant.world_frame()
        ).ravel()
        errors.append(np.linalg.norm(p_WT - circle.p(t)))
        heights.append(p_WT[2])
        z_F = F.CalcRotationMatrixInWorld(plant_context).matrix()[:, 2]
        tilts.append(np.degrees(np.arccos(np.clip(-z_F[2], -1.0, 1.0))))
    theta_hat = controller.get_theta_hat(controller.GetMyContextFromRoot(root))
    # heights: the tool point's over the base plane.
    return (
        times,
        np.array(errors),
        np.array(tilts),
        theta_hat,
        np.array(heights),
    )


def test_tracks_circle_with_inertia_error():
    """The tool tracks a 0.08 m circle at 1 rad/s: RMS error under 5 mm
    after 2 s, the tool axis vertical."""
    times, errors, tilts, theta_hat, _ = _run(
        duration=4.0, valid=1.0, radius=0.08
    )
    late = times > 2.0
    rms = np.sqrt(np.mean(errors[late] ** 2))
    assert rms < 5e-3, f"RMS tracking error {rms * 1e3:.2f} mm"
    assert errors.max() < 0.02
    assert tilts[times > 1.0].max() < 2.0
    assert np.all(np.isfinite(theta_hat))


def test_holds_still_when_measurement_invalid():
    """X_s_valid = 0 from the start: the arm holds its posture under the
    perturbed model (gravity compensation + damping + adaptation)."""
    times, errors, _, _, _ = _run(duration=1.5, valid=0.0, radius=0.0)
    assert errors.max() < 5e-3, f"drift {errors.max() * 1e3:.2f} mm"


def test_the_floor_limits_only_a_descent_near_it():
    """``floor_limited_task``: v_z >= K (floor - height), the rest kept;
    above the floor by more than |v_z| / K nothing changes, below it the
    tool point rises."""
    v = np.array([0.1, -0.2, -0.3])
    np.testing.assert_array_equal(
        floor_limited_task(v_task=v, height=0.5, floor=0.1, rate=5.0), v
    )
    near = floor_limited_task(v_task=v, height=0.12, floor=0.1, rate=5.0)
    np.testing.assert_allclose(near, [0.1, -0.2, -0.1], rtol=1e-12)
    below = floor_limited_task(v_task=v, height=0.08, floor=0.1, rate=5.0)
    np.testing.assert_allclose(below, [0.1, -0.2, 0.1], rtol=1e-12)
    np.testing.assert_array_equal(
        floor_limited_task(v_task=v, height=-1.0, floor=None, rate=5.0), v
    )
    up = np.array([0.0, 0.0, 0.2])  # rising faster than the damper asks
    np.testing.assert_array_equal(
        floor_limited_task(v_task=up, height=0.09, floor=0.1, rate=5.0), up
    )


def test_a_desired_point_under_the_floor_stops_the_tool_over_it():
    """Asked down from 0.35 m to 0.05 m over the base plane, the tool
    point goes there without a floor, and with a floor at 0.15 m it
    stays within 5 mm over it (wide seed 1013 drove a fingertip into the
    table at 1.07 kN for a desired point under it)."""
    *_, free = _run(duration=3.0, valid=1.0, radius=0.0, height=0.05)
    assert free[-1] < 0.06
    *_, floored = _run(
        duration=3.0,
        valid=1.0,
        radius=0.0,
        height=0.05,
        gains=AdaptiveGains(floor_height=0.15),
    )
    assert floored.min() > 0.145
    assert floored[-1] < 0.16
