"""The controller's nominal stereo model, made from what a bench knows.

The controller may use a nominal stereo-rig model (intrinsics and baseline)
that is deliberately off from the simulated cameras. This module
makes it from the scenario's head description and a relative error, and
picks the user-defined virtual composite cameras of P2 sec. II-C for a
workspace in front of the head.
"""

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix

from push_servo.scene.scenario import StereoHeadConfig
from push_servo.stereo.rig import StereoRig, intrinsics_matrix, perturb_rig
from push_servo.stereo.visual_space import (
    VirtualCameras,
    choose_virtual_cameras,
)

# The working volume in the left camera frame (m) for the virtual cameras:
# what lies in front of a head that looks at a table 1 to 2.5 m away.
P_V_MIN = np.array([-0.9, -0.9, 0.6])
P_V_MAX = np.array([0.9, 0.9, 2.6])


def true_rig(*, config: StereoHeadConfig) -> StereoRig:
    """The simulated cameras' rig (ground truth, for tests and scoring)."""
    camera = config.camera
    K = intrinsics_matrix(
        focal_x=config.focal_px,
        focal_y=config.focal_px,
        center_x=camera.width / 2 - 0.5,
        center_y=camera.height / 2 - 0.5,
    )
    return StereoRig.side_by_side(K_l=K, K_r=K, baseline=config.baseline)


def nominal_rig(
    *, config: StereoHeadConfig, error: float, rng: np.random.Generator
) -> StereoRig:
    """The controller's rig model: focal lengths and baseline off by up to
    ``error`` (relative), principal points by up to ``error / 5`` (a
    relative error of the principal point is a large pixel error, see
    ``perturb_rig``)."""
    return perturb_rig(
        rig=true_rig(config=config),
        error=error,
        rng=rng,
        principal_point_error=error / 5,
    )


def virtual_cameras(*, rig: StereoRig) -> VirtualCameras:
    """Virtual composite cameras (P2 sec. II-C, Remark 1) for the working
    volume in front of the head, with the nominal left focal length."""
    return choose_virtual_cameras(
        p_V_min=P_V_MIN,
        p_V_max=P_V_MAX,
        f_beta=float(rig.K_l[0, 0]),
        cx=float(rig.K_l[0, 2]),
        cy=float(rig.K_l[1, 2]),
    )


def rotation_guess(
    *, R_true: RotationMatrix, error_deg: float, rng: np.random.Generator
) -> RotationMatrix:
    """A rough guess of a rotation: the truth turned by ``error_deg`` about
    a random axis (the bench's eyeballed head orientation, which the online
    estimate of P2 eq. 15 replaces once the arm has moved)."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return RotationMatrix(AngleAxis(np.deg2rad(error_deg), axis)) @ R_true
