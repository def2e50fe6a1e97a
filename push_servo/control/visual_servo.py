"""The visual servo of one arm: P2's chain from two marker pixels and the
joint state to torques.

:func:`AddVisualServo` adds, for one arm, the arm's own forward
kinematics of the tool point (:class:`ToolPointKinematics`, for the
rotation estimate and the monocular fix), the stereo visual space
(:class:`StereoVisualSpace`, P2 sec. II: triangulation, visual position
eq. 2-8, image Jacobian eq. 12, online R_ClW eq. 15; one image and the
arm's motion while the other loses the marker) and
the adaptive torque controller (:class:`AdaptiveVisualTorqueController`,
P2 sec. III, eq. 19-27), optionally with an enable flag ANDed into the
controller's ``X_s_valid``. It connects them and returns the ports left to
the caller (:class:`VisualServo`): the park controller and the track
diagram both build their arms with it.
"""

import dataclasses as dc

from pydrake.systems.framework import DiagramBuilder, InputPort, OutputPort

from push_servo.control.adaptive_controller import (
    AdaptiveGains,
    AdaptiveVisualTorqueController,
)
from push_servo.control.nominal_arm import NominalArm, NominalServo
from push_servo.control.tool_kinematics import ToolPointKinematics
from push_servo.perception.validity import AllValid
from push_servo.stereo.rotation_estimator import RotationEstimatorParams
from push_servo.stereo.stereo_visual_space_system import StereoVisualSpace

SIDES = ("left", "right")


@dc.dataclass
class VisualServo:
    """The systems :func:`AddVisualServo` added and the ports it left.

    Inputs to connect: ``pixel[side]`` (2, px) and ``pixel_valid[side]``
    (1) of the marker in each image (``side`` in ``SIDES``); every port of
    ``state`` to the arm's (q, qdot); ``X_sd`` (3, px) and ``Xdot_sd`` (3,
    px/s), the desired visual trajectory; ``enable`` (1; None unless asked
    for), which gates the servo with the stereo ``valid``; ``z_des``
    (3, optional), the tool axis to hold in the arm's base frame (vertical
    unconnected; ``control.tool_lean``). Outputs:
    ``marker_valid`` (the tool point is known: a stereo, a monocular or
    a blind fix), ``marker_seen`` (an image sees it), ``left_pixel`` (the
    marker in the left image, seen or projected), ``p_ClT``, ``X_s``,
    ``R_ClW``, ``valid`` (of the stereo visual space) and ``tau``.
    """

    kinematics: ToolPointKinematics
    stereo: StereoVisualSpace
    controller: AdaptiveVisualTorqueController
    pixel: dict[str, InputPort]
    pixel_valid: dict[str, InputPort]
    state: tuple[InputPort, ...]
    X_sd: InputPort
    Xdot_sd: InputPort
    enable: InputPort | None
    z_des: InputPort
    marker_valid: OutputPort
    marker_seen: OutputPort
    left_pixel: OutputPort
    p_ClT: OutputPort
    X_s: OutputPort
    R_ClW: OutputPort
    valid: OutputPort
    tau: OutputPort


def AddVisualServo(
    builder: DiagramBuilder,
    *,
    arm: NominalArm,
    nominal: NominalServo,
    estimator: RotationEstimatorParams | None = None,
    gains: AdaptiveGains | None = None,
    with_enable: bool = True,
) -> VisualServo:
    """Adds the visual servo of ``arm`` (see the module docstring).

    The systems are named ``{arm}_tool_point_kinematics``,
    ``{arm}_stereo_visual_space``, ``{arm}_servo_enable`` (with
    ``with_enable``) and ``{arm}_adaptive_controller``.

    Args:
        builder: where to add them.
        arm: the arm's nominal model.
        nominal: the rig, virtual cameras, camera sampling (the rotation
            update runs 1 ms after each frame) and the servo's settings
            (``torque_period``, ``rotation_window``, ``estimate_rotation``).
        estimator: the rotation estimator's window parameters; default
            ``RotationEstimatorParams()`` (StereoVisualSpace's own).
        gains: the controller's; default ``AdaptiveGains()``.
        with_enable: add the ``enable`` input.
    """
    n = arm.name
    if estimator is None:
        estimator = RotationEstimatorParams()
    kinematics = builder.AddSystem(ToolPointKinematics(plant=arm.plant))
    kinematics.set_name(f"{n}_tool_point_kinematics")
    stereo = builder.AddSystem(
        StereoVisualSpace(
            rig=nominal.rig,
            cameras=nominal.cameras,
            period=nominal.camera_period,
            estimate_rotation=nominal.estimate_rotation,
            offset=nominal.camera_offset + 0.001,
            window_length=nominal.rotation_window,
            max_blind_time=nominal.max_blind_time,
            initial_R_ClW=arm.R_ClB_guess,
            **dc.asdict(estimator),
        )
    )
    stereo.set_name(f"{n}_stereo_visual_space")
    builder.Connect(kinematics.get_output_port(), stereo.GetInputPort("p_WT"))
    X_s_valid = stereo.GetOutputPort("valid")
    enable = None
    if with_enable:
        servo_enable = builder.AddSystem(AllValid(num_inputs=2))
        servo_enable.set_name(f"{n}_servo_enable")
        builder.Connect(X_s_valid, servo_enable.get_input_port(0))
        enable = servo_enable.get_input_port(1)
        X_s_valid = servo_enable.get_output_port()
    controller = builder.AddSystem(
        AdaptiveVisualTorqueController(
            plant=arm.plant,
            model_instance=arm.plant.GetModelInstanceByName(n),
            frame_F=arm.plant.GetFrameByName("marker"),
            p_FT=(0.0, 0.0, 0.0),
            period=nominal.torque_period,
            gains=gains,
            theta_hat_initial=arm.theta_hat0,
            q_nominal=arm.q_nominal,
        )
    )
    controller.set_name(f"{n}_adaptive_controller")
    builder.Connect(stereo.GetOutputPort("X_s"), controller.GetInputPort("X_s"))
    builder.Connect(X_s_valid, controller.GetInputPort("X_s_valid"))
    builder.Connect(
        stereo.GetOutputPort("J_img"), controller.GetInputPort("J_img")
    )
    return VisualServo(
        kinematics=kinematics,
        stereo=stereo,
        controller=controller,
        pixel={side: stereo.GetInputPort(f"{side}_pixel") for side in SIDES},
        pixel_valid={
            side: stereo.GetInputPort(f"{side}_pixel_valid") for side in SIDES
        },
        state=(
            kinematics.get_input_port(),
            controller.GetInputPort("arm_state"),
        ),
        X_sd=controller.GetInputPort("X_sd"),
        Xdot_sd=controller.GetInputPort("Xdot_sd"),
        enable=enable,
        z_des=controller.GetInputPort("z_des_W"),
        marker_valid=stereo.GetOutputPort("valid"),
        marker_seen=stereo.GetOutputPort("seen"),
        left_pixel=stereo.GetOutputPort("left_pixel_estimate"),
        p_ClT=stereo.GetOutputPort("p_ClT"),
        X_s=stereo.GetOutputPort("X_s"),
        R_ClW=stereo.GetOutputPort("R_ClW"),
        valid=stereo.GetOutputPort("valid"),
        tau=controller.GetOutputPort("tau"),
    )
