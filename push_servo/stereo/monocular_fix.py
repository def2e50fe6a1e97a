"""The tool point from one image and the arm's own motion, as plain
functions (``StereoVisualSpace`` uses them while one image loses the
marker).

With a stereo fix ``(p_WT0, p_ClT0)`` (the arm's forward kinematics and
the triangulated point at the same frame) and the current estimate
``R_ClW`` (P2 eq. 15), the point now is predicted from the arm's own
motion, ``p_ClT_pred = p_ClT0 + R_ClW (p_WT - p_WT0)``: P2's J_s qdot
prediction, integrated. The one image that still sees the marker fixes
the two directions across its viewing ray: the estimate is the point of
that ray nearest the prediction, so only the depth along the ray is dead
reckoned.
"""

import numpy as np

SIDES = ("left", "right")


def predicted_point(*, p_ClT0, p_WT0, p_WT, R_ClW) -> np.ndarray:
    """``p_ClT0 + R_ClW (p_WT - p_WT0)`` (m, left camera frame)."""
    return np.asarray(p_ClT0, float) + np.asarray(R_ClW, float) @ (
        np.asarray(p_WT, float) - np.asarray(p_WT0, float)
    )


def viewing_ray(*, rig, side: str, uv) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction) in the left camera frame of the ray
    through pixel ``uv`` of camera ``side`` of the nominal ``rig``."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    K = rig.K_l if side == "left" else rig.K_r
    d = np.linalg.solve(K, np.array([uv[0], uv[1], 1.0]))
    if side == "left":
        origin = np.zeros(3)
    else:
        origin = np.array(rig.p_ClCr, float)
        d = rig.R_ClCr @ d
    return origin, d / np.linalg.norm(d)


def nearest_on_ray(*, rig, side: str, uv, p_ClQ) -> np.ndarray:
    """The point of the viewing ray of ``uv`` (camera ``side``) nearest
    ``p_ClQ`` (m, left camera frame)."""
    origin, d = viewing_ray(rig=rig, side=side, uv=uv)
    return origin + d * float(d @ (np.asarray(p_ClQ, float) - origin))
