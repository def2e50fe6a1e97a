"""Geometry helpers shared by the stereo tests."""

import numpy as np


def rotation_angle_deg(R_a, R_b):
    """Angle [deg] of the rotation R_a R_b^T."""
    c = (np.trace(R_a @ R_b.T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def rotation_about(axis, angle):
    """Rodrigues' formula."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def look_at(*, p_WEye, p_WTarget, up_W=(1.0, 0.0, 0.0)):
    """(R_ClW, p_ClWo) of a camera (+z forward, +y down) at p_WEye."""
    z = np.asarray(p_WTarget, float) - np.asarray(p_WEye, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, up_W)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R_WCl = np.column_stack([x, y, z])
    R_ClW = R_WCl.T
    return R_ClW, -R_ClW @ np.asarray(p_WEye, float)


def sample_box(rng, low, high, n):
    """n points uniform in the box [low, high]."""
    low, high = np.asarray(low, float), np.asarray(high, float)
    return low + (high - low) * rng.random((n, 3))


def world_to_camera(p_WQ, R_ClW, p_ClWo):
    """p_ClQ = R_ClW p_WQ + p_ClWo for (3,) or (N, 3) points (P2 eq. 11)."""
    return np.asarray(p_WQ, float) @ R_ClW.T + p_ClWo
