"""Shared scene for the stereo tests: a true rig looking down at a table."""

import numpy as np
import pytest
from stereo_test_helpers import look_at, rotation_about

from push_servo.stereo.rig import StereoRig, intrinsics_matrix


@pytest.fixture
def true_rig():
    """A slightly asymmetric rig with a 1 degree toe-in of the right camera."""
    K_l = intrinsics_matrix(
        focal_x=600.0, focal_y=602.0, center_x=320.0, center_y=240.0
    )
    K_r = intrinsics_matrix(
        focal_x=610.0, focal_y=608.0, center_x=318.0, center_y=243.0
    )
    return StereoRig(
        K_l=K_l,
        K_r=K_r,
        R_ClCr=rotation_about([0, 1, 0], np.radians(-1.0)),
        p_ClCr=np.array([0.15, 0.002, -0.001]),
    )


@pytest.fixture
def camera_pose():
    """(R_ClW, p_ClWo): stereo head 1.4 m above the table, tilted."""
    return look_at(p_WEye=[0.2, 0.1, 1.5], p_WTarget=[0.6, 0.0, 0.1])


@pytest.fixture
def workspace_W():
    """Tool-point workspace in W: (low, high) corners [m]."""
    return np.array([0.35, -0.45, 0.02]), np.array([0.8, 0.45, 0.35])
