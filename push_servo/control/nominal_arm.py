"""The nominal models of the visual servo: what the bench gives a
controller instead of calibration.

:func:`make_nominal_servo` makes them from a scenario and its
``controller`` section (``ControllerConfig``): the stereo rig off by
``rig_error`` with its virtual cameras (``stereo.nominal_model``), and for
each arm (:func:`make_nominal_arm`) its own kinematics, inertial parameters
off by ``inertia_error`` and a rough guess of the camera-to-base rotation,
``rotation_prior_error_deg`` off the truth; with them the servo's rates and
switches (``torque_period``, ``rotation_window``, ``estimate_rotation``,
``max_blind_time``)
and the cameras' sampling. Both the park and the track diagrams use it, so
the random draws (rig, then per arm the inertia and the rotation prior)
come in one order for both.
"""

import dataclasses as dc
from collections.abc import Sequence

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

from push_servo.control.adaptive_law import Z_DOWN_W
from push_servo.control.regressor import perturb_parameters, true_parameters
from push_servo.perception.sampling import camera_sampling
from push_servo.scene.builder import MakeArmControlPlant, X_WBase
from push_servo.scene.scenario import (
    ArmConfig,
    ControllerConfig,
    Scenario,
    StereoHeadConfig,
)
from push_servo.scene.stereo_head import camera_configs, stereo_camera_poses
from push_servo.stereo.nominal_model import (
    nominal_rig,
    rotation_guess,
    virtual_cameras,
)
from push_servo.stereo.rig import StereoRig
from push_servo.stereo.visual_space import VirtualCameras


@dc.dataclass
class NominalArm:
    """One arm as its controller knows it."""

    name: str
    plant: MultibodyPlant
    theta_hat0: np.ndarray
    q_nominal: np.ndarray
    R_ClB_guess: np.ndarray
    tool_axis_B: np.ndarray = dc.field(default_factory=Z_DOWN_W.copy)
    """The tool axis fully leaned (the arm's base frame; ``tool_axis``),
    which ``control.tool_lean`` leans the tool to when the markers are
    near."""
    X_WB: RigidTransform = dc.field(default_factory=RigidTransform)
    """The arm's base on the table: the robot cell's own layout
    (``ArmConfig.base_xy_yaw``), not the camera's calibration."""
    cell: ArmConfig | None = None
    """The arm in the robot cell (its name, base and tool models), which
    ``control.arm_clearance`` places with the other arm's to keep the two
    apart: the cell's layout, not the camera's calibration."""


@dc.dataclass
class NominalServo:
    """What the visual servo of the arms is given instead of calibration:
    the nominal stereo rig and its virtual cameras, the nominal arms, the
    cameras' sampling (``camera_sampling``; timing is not calibration) and
    the servo's settings of ``ControllerConfig``."""

    rig: StereoRig
    cameras: VirtualCameras
    arms: list[NominalArm]
    camera_period: float
    camera_offset: float
    torque_period: float
    rotation_window: int
    estimate_rotation: bool
    max_blind_time: float


def true_R_ClB(*, head: StereoHeadConfig, arm: ArmConfig) -> RotationMatrix:
    """Ground truth: the orientation of the arm's base frame in the left
    camera frame at the head's initial pose (the bench uses it only to make
    the rough prior; scoring reads it)."""
    X_WL, _ = stereo_camera_poses(config=head)
    X_WB = X_WBase(xy_yaw=arm.base_xy_yaw)
    return X_WL.rotation().inverse() @ X_WB.rotation()


TOOL_LEAN_DEG = 10.0
"""How far each tool leans from the vertical, its wrist away from the other
arms (``tool_axis``). With the tools vertical, two fingertips 0.20 m apart
on one face (the pushing points of a 0.30 m face) put the arms' forearms
into each other: the nominal tool-down IK's postures at fingertip height
0.05 m, 0.45-0.60 m out, the face at 0-30 deg, give a clearance between
the arms of -0.4 to -1.7 cm (-5 cm at 0.16 m apart); leaned by 10 deg,
+9.4 to +11 cm (+4 to +7 cm at 0.16 m). Wide seeds 1009, 1014 and 1018
met arm on arm so (link 5 on link 5 or 6, 0.5-2.3 kN). The lean is taken
only while the markers are near (``control.tool_lean``). The fingertip
then stands 0.075 sin 10 deg = 1.3 cm towards the other arm from its
marker (and 1 mm higher), which the planner does not correct."""


def tool_axis(*, arm: ArmConfig, others: Sequence[ArmConfig]) -> np.ndarray:
    """The tool axis (unit, wrist to fingertip, in ``arm``'s base frame)
    fully leaned: straight down, leaned by ``TOOL_LEAN_DEG`` towards
    the mean of the other arms' bases on the table, so that the wrist
    stands away from them. Straight down without other arms. The arms'
    placement on the table is the robot cell's own layout, not the
    camera's calibration."""
    if not others:
        return Z_DOWN_W.copy()
    X_WB = X_WBase(xy_yaw=arm.base_xy_yaw)
    p_W = np.mean(
        [X_WBase(xy_yaw=other.base_xy_yaw).translation() for other in others],
        axis=0,
    )
    towards = X_WB.inverse() @ p_W
    towards[2] = 0.0
    norm = np.linalg.norm(towards)
    if norm < 1e-9:
        return Z_DOWN_W.copy()
    lean = np.radians(TOOL_LEAN_DEG)
    return np.cos(lean) * Z_DOWN_W + np.sin(lean) * towards / norm


def make_nominal_arm(
    *,
    arm: ArmConfig,
    head: StereoHeadConfig,
    config: ControllerConfig,
    rng: np.random.Generator,
    others: Sequence[ArmConfig] = (),
) -> NominalArm:
    """The arm's nominal model: its own kinematics (``MakeArmControlPlant``),
    inertial parameters off by ``config.inertia_error`` and the rotation
    prior ``config.rotation_prior_error_deg`` off (draws: inertia, then
    rotation), and the tool axis its servo holds (``tool_axis``, leaned
    away from ``others``)."""
    plant = MakeArmControlPlant(arm_config=arm)
    theta = true_parameters(
        plant=plant,
        context=plant.CreateDefaultContext(),
        model_instance=plant.GetModelInstanceByName(arm.name),
    )
    theta_hat0 = perturb_parameters(
        theta=theta,
        rng=rng,
        error=config.inertia_error,
        num_bodies=plant.num_bodies() - 1,
    )
    R_ClB_guess = rotation_guess(
        R_true=true_R_ClB(head=head, arm=arm),
        error_deg=config.rotation_prior_error_deg,
        rng=rng,
    )
    return NominalArm(
        name=arm.name,
        plant=plant,
        theta_hat0=theta_hat0,
        q_nominal=np.asarray(arm.q0, float),
        R_ClB_guess=R_ClB_guess.matrix(),
        tool_axis_B=tool_axis(arm=arm, others=list(others)),
        X_WB=X_WBase(xy_yaw=arm.base_xy_yaw),
        cell=arm,
    )


def make_nominal_servo(
    *, scenario: Scenario, rng: np.random.Generator
) -> NominalServo:
    """The nominal models of all the scenario's arms (draws: the rig, then
    each arm in turn)."""
    head = scenario.stereo_head
    config = scenario.controller
    rig = nominal_rig(config=head, error=config.rig_error, rng=rng)
    arms = [
        make_nominal_arm(
            arm=arm,
            head=head,
            config=config,
            rng=rng,
            others=[other for other in scenario.arms if other is not arm],
        )
        for arm in scenario.arms
    ]
    left, _ = camera_configs(config=head)
    period, offset = camera_sampling(camera=left)
    return NominalServo(
        rig=rig,
        cameras=virtual_cameras(rig=rig),
        arms=arms,
        camera_period=period,
        camera_offset=offset,
        torque_period=config.torque_period,
        rotation_window=config.rotation_window,
        estimate_rotation=config.estimate_rotation,
        max_blind_time=config.max_blind_time,
    )
