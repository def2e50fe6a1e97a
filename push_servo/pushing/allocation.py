"""Pusher velocities from the object's motion (P1 sec. 2 and 6.2).

- P1 eq. (5): the velocity of a pushing point ``P = G + r`` of an object
  moving with speed ``v`` along ``y`` and angular speed ``omega`` is
  ``v y + omega z x r``; in the object frame (``x`` to the right of ``y``,
  ``x x y = z`` up) its components are ``[-r_y omega, v + r_x omega]``.
- P1 eq. (65): a contact-tracking velocity ``v_T = -k_e [((e^T x) x)^T x_F,
  ((e^T x) x)^T y_F]`` that corrects the tool's offset along the object's
  ``x`` axis; the offset along ``y`` is held by the contact itself.
- P1 eq. (66)-(67): the tool velocity ``v_F = [v_P^T x_F, v_P^T y_F] + v_T``
  in the tool-tip frame ``(x_F, y_F)``.

Sign of ``e`` in eq. (65). P1 calls ``e`` "the vector from the tool tip to
the pushing point"; with that ``e`` the minus sign of (65) would drive the
tool *away* from the point. We take ``e = p_tool - p_point`` (from the
pushing point to the tool), for which (65) converges with rate ``k_e``.

Everything here works in image coordinates (px, px/s): ``G``, the pushing
points and the tool positions are pixels; ``y`` and ``x`` are the image
directions of the object axes; ``(x_F, y_F)`` default to the image axes
``(1, 0), (0, 1)``, so the tool velocity is an image velocity. With
``y_down=True`` (pixels, v down) the rotation ``z x r`` is taken
counter-clockwise *as seen from above* (see ``polar_state``), i.e.
``omega z x r = omega (r_v, -r_u)`` in pixel components.
"""

import dataclasses

import numpy as np

from push_servo.pushing.polar_state import homography_jacobian


def perp(*, r, y_down=True):
    """``z x r``: ``r`` rotated by +90 deg seen from above, ``(..., 2)``."""
    r = np.asarray(r, dtype=float)
    if y_down:
        return np.stack([r[..., 1], -r[..., 0]], axis=-1)
    return np.stack([-r[..., 1], r[..., 0]], axis=-1)


def pusher_velocities(*, v, omega, r_left, r_right):
    """P1 eq. (5) in the object frame.

    Args:
        v: linear speed along ``y``.
        omega: angular speed (counter-clockwise positive).
        r_left: ``(r_Lx, r_Ly)``, ``G -> P_L`` in the object frame.
        r_right: ``(r_Rx, r_Ry)``.

    Returns:
        ``(v_L, v_R)``, each ``[x, y]`` components in the object frame.
    """

    def one(r):
        M = np.array([[0.0, -r[1]], [1.0, r[0]]])
        return M @ np.array([v, omega])

    return one(np.asarray(r_left, float)), one(np.asarray(r_right, float))


def pushing_point_velocity(*, v, omega, y, r, y_down=True):
    """P1 eq. (5) as a vector: ``v y + omega z x r`` (frame free).

    ``y`` is the unit motion direction and ``r`` the vector ``G -> P`` in
    the same coordinates (e.g. pixels); equal to ``pusher_velocities`` in
    any orthonormal frame whose second axis is ``y``.
    """
    y = np.asarray(y, dtype=float)
    return v * y + omega * perp(r=r, y_down=y_down)


def tracking_velocity(
    *, p_point, p_tool, x_axis, k_e, x_F=(1.0, 0.0), y_F=(0.0, 1.0)
):
    """P1 eq. (65) with ``e = p_tool - p_point`` (see module note).

    Returns the tool-frame components ``[v_T^T x_F, v_T^T y_F]``.
    """
    x = np.asarray(x_axis, dtype=float)
    x = x / np.linalg.norm(x)
    e = np.asarray(p_tool, dtype=float) - np.asarray(p_point, dtype=float)
    along = (e @ x) * x
    return -k_e * np.array([along @ np.asarray(x_F), along @ np.asarray(y_F)])


def tool_velocity(*, v_point, v_track, x_F=(1.0, 0.0), y_F=(0.0, 1.0)):
    """P1 eq. (66)/(67): ``[v_P^T x_F, v_P^T y_F] + v_T``."""
    v_point = np.asarray(v_point, dtype=float)
    return np.array([v_point @ np.asarray(x_F), v_point @ np.asarray(y_F)]) + (
        np.asarray(v_track, dtype=float)
    )


@dataclasses.dataclass
class Allocation:
    """Output of ``allocate`` (image units)."""

    v_point_left: np.ndarray
    """Eq. (5) velocity of ``P_L`` (px/s)."""
    v_point_right: np.ndarray
    v_track_left: np.ndarray
    """Eq. (65) tracking term of the left tool (tool frame)."""
    v_track_right: np.ndarray
    v_tool_left: np.ndarray
    """Eq. (66): the left tool's desired velocity (tool frame)."""
    v_tool_right: np.ndarray
    """Eq. (67)."""
    e_left: np.ndarray
    """``p_tool - p_point`` for the left tool (px)."""
    e_right: np.ndarray


def allocate(
    *,
    v,
    omega,
    G,
    y_axis,
    x_axis,
    p_left,
    p_right,
    tool_left,
    tool_right,
    k_e,
    x_F=(1.0, 0.0),
    y_F=(0.0, 1.0),
    y_down=True,
) -> Allocation:
    """Desired image velocities of both tools, P1 eq. (5), (65)-(67).

    Args:
        v, omega: the object's commanded motion (px/s, rad/s).
        G: image mass centre (px).
        y_axis: unit image direction of the motion direction ``y``.
        x_axis: image direction of the object's ``x`` axis (used by 65).
        p_left, p_right: current image pushing points (px).
        tool_left, tool_right: current image tool positions (px).
        k_e: tracking gain (1/s).
        x_F, y_F: tool-tip frame axes in the image (default image axes).
        y_down: pixel convention (see module note).
    """
    G = np.asarray(G, dtype=float)
    out = {}
    for side, p, tool in (
        ("left", p_left, tool_left),
        ("right", p_right, tool_right),
    ):
        p = np.asarray(p, dtype=float)
        v_point = pushing_point_velocity(
            v=v, omega=omega, y=y_axis, r=p - G, y_down=y_down
        )
        v_track = tracking_velocity(
            p_point=p, p_tool=tool, x_axis=x_axis, k_e=k_e, x_F=x_F, y_F=y_F
        )
        out[f"v_point_{side}"] = v_point
        out[f"v_track_{side}"] = v_track
        out[f"v_tool_{side}"] = tool_velocity(
            v_point=v_point, v_track=v_track, x_F=x_F, y_F=y_F
        )
        out[f"e_{side}"] = np.asarray(tool, dtype=float) - p
    return Allocation(**out)


def rigid_pushing_point_velocity(*, v, omega, H_IO, y_obj, p_obj, p_ref=None):
    """P1 eq. (5) in the object's metric top-face frame, mapped into the
    image: the image velocity of the box-fixed point ``p_obj`` when the box
    moves at ``v`` along ``y_obj`` and turns at ``omega`` about its centre.

    P1 applies eq. (5) to image vectors, which describes a rigid motion only
    for an affine camera. Under perspective the two pushers' image
    velocities then disagree with any rigid motion of the box, and the box
    slides sideways. Here the motion is rigid in the object-fixed
    coordinates (metric, from the homography ``H_IO`` of the ordered
    corners; no calibration), and its image follows from the Jacobian of
    ``H_IO``. ``v`` is in image pixels per second, converted with the image
    scale along ``y_obj`` at the centre; ``omega`` is counter-clockwise
    seen from above (rad/s).

    ``p_ref`` (object coordinates, default the centre) is the point that
    moves at ``v`` along ``y_obj`` and about which the box turns.
    """
    y_obj = np.asarray(y_obj, float) / np.linalg.norm(y_obj)
    p_ref = np.zeros(2) if p_ref is None else np.asarray(p_ref, float)
    r = np.asarray(p_obj, float) - p_ref
    px_per_m = np.linalg.norm(homography_jacobian(H=H_IO, p=p_ref) @ y_obj)
    v_obj = (v / px_per_m) * y_obj + omega * np.array([-r[1], r[0]])
    return homography_jacobian(H=H_IO, p=np.asarray(p_obj, float)) @ v_obj


def rigid_tracking_velocity(*, H_IO, y_obj, p_obj, p_tool, k_e, deadband=0.0):
    """P1 eq. (65) in the object's metric top-face frame, mapped into the
    image: ``-k_e ((e . x) x)`` with ``e = tool - point`` measured in
    object coordinates (the tool pixel through the inverse homography).

    In the image, the axes of a perspective view of the box are not
    orthogonal, so the image offset between the tool (which sits a fingertip
    radius behind the pushing point, along y) and the point leaks into the
    image x direction and drives the tool sideways; in object coordinates
    the two components are separate. Offsets within ``deadband`` (m) are
    left alone: with contacts that do not slip, correcting them drags the
    box sideways instead of sliding the tool.
    """
    y_obj = np.asarray(y_obj, float) / np.linalg.norm(y_obj)
    x_obj = np.array([y_obj[1], -y_obj[0]])
    p_obj = np.asarray(p_obj, float)
    tool = np.linalg.solve(H_IO, np.array([*p_tool, 1.0]))
    e = tool[:2] / tool[2] - p_obj
    lateral = e @ x_obj
    lateral = np.sign(lateral) * max(abs(lateral) - deadband, 0.0)
    v_obj = -k_e * lateral * x_obj
    return homography_jacobian(H=H_IO, p=p_obj) @ v_obj
