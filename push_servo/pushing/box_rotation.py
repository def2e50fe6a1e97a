"""Turning the box in place with a couple: two pushers on opposite faces.

P1 pushes with both pushers on one face, so the box can only follow a
forward-only unicycle path whose tightest turn is the pushers' lever arm.
A start close to the goal with a large heading error then has no path
(campaign seeds 1, 2, 3, 8, 12, 19, 20). Two equal and opposite pushes on
the two faces that look towards the arms, at points offset along those
faces, form a pure couple: the box turns about its centre of friction and
does not translate. This module holds the plain geometry; the supervisor
(``park.supervisor``, phase ``TURN``) sequences it.

Everything is in the metric object-fixed coordinates of
``polar_state.canonical_corners`` and in the image, through the top face's
homography ``H_IO``: no calibration.

- ``heading_error``: P1's ``phi_bar`` (eq. 6) of the current corners
  against the target corners.
- ``couple_contacts``: for a sense, the faces and points: the box axis
  most nearly along the line between the two arms' markers (taken onto
  the top face's plane) gives
  the two faces, each arm pushes the face whose outward normal looks
  towards it, and the point on each face is chosen so that both pushes
  turn the box the same way (the torque of an inward push at face
  coordinate ``s`` along the face tangent is ``s`` times the force). The
  arm whose face end nearest the arms gives that sense pushes near that
  end (``corner_margin`` from it); the other pushes at the middle of its
  face (or nearer the arms, ``shift``, for a lever that much shorter), so
  that neither reaches far from the arms.
- ``rotated_point``: an object point carried by a rotation of the box
  about its centre (where a pusher must be once the box has turned).
- ``homography_after_zoom``: the contact-time homography carried through
  a zoom of the cameras, so that the turn's path stays on the table.
- ``turn_to_zero``: how far to turn so that the motion axis points at
  the goal (``alpha_bar`` = 0) or the box has the goal heading
  (``phi_bar`` = 0).
"""

import dataclasses as dc
import math

import numpy as np

from push_servo.pushing.polar_state import (
    apply_homography,
    canonical_corners,
    polar_state_from_corners,
)


def rotation_matrix(angle: float) -> np.ndarray:
    """The 2-D rotation by ``angle`` (rad, counter-clockwise)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def rotated_point(*, p_obj, angle: float) -> np.ndarray:
    """Object point ``p_obj`` after the box turns by ``angle`` about its
    centre (the object origin), in the box's current object coordinates."""
    return rotation_matrix(angle) @ np.asarray(p_obj, float)


def turn_since(*, H_then, corners, size) -> float:
    """How far (rad, signed, in the object frame of ``H_then``) the box has
    turned since its top face's homography was ``H_then``: the rotation
    of the least-squares rigid fit of its nominal corners onto the
    corners now taken back through ``H_then`` (the top face stays on its
    plane, so that map is metric: no calibration).

    ``phi_bar``, an angle in the image, is not: from a head 37 deg above
    the table (wide seed 1015) a 36 deg turn changed it by 27 deg, and a
    turn measured so ran 14 deg past its plan.
    """
    H_then = np.asarray(H_then, float)
    if not np.all(np.isfinite(H_then)) or abs(np.linalg.det(H_then)) < 1e-12:
        return math.nan
    q = apply_homography(
        H=np.linalg.inv(H_then), p=np.asarray(corners, float).reshape(4, 2)
    )
    c = canonical_corners(size=size)
    q = q - q.mean(axis=0)
    cross = float(np.sum(c[:, 0] * q[:, 1] - c[:, 1] * q[:, 0]))
    dot = float(np.sum(c[:, 0] * q[:, 0] + c[:, 1] * q[:, 1]))
    return math.atan2(cross, dot)


def heading_error(*, corners, target_corners, size) -> float:
    """``phi_bar`` (rad) of ``corners`` against ``target_corners``."""
    state = polar_state_from_corners(
        corners=np.asarray(corners, float).reshape(4, 2),
        target_corners=np.asarray(target_corners, float).reshape(4, 2),
        y_obj=np.array([0.0, 1.0]),
        size=size,
    )
    return float(state[2])


def turned_corners(*, H_IO, size, angle: float) -> np.ndarray:
    """The image corners of the box turned by ``angle`` about its centre."""
    q = canonical_corners(size=size) @ rotation_matrix(angle).T
    return apply_homography(H=H_IO, p=q)


def state_after_turn(*, H_IO, target_corners, size, y_obj, angle) -> np.ndarray:
    """P1's image state ``[rho_bar, alpha_bar, phi_bar]`` (eq. 6) of the
    box turned in place by ``angle`` (rad, object frame)."""
    return polar_state_from_corners(
        corners=turned_corners(H_IO=H_IO, size=size, angle=angle),
        target_corners=np.asarray(target_corners, float).reshape(4, 2),
        y_obj=np.asarray(y_obj, float),
        size=size,
    )


def turn_to_zero(*, H_IO, target_corners, size, y_obj, component, step_deg=1.0):
    """The in-place turn (rad, object frame, signed) that brings
    ``alpha_bar`` (``component`` 1: the motion axis ``y_obj`` points at
    the goal) or ``phi_bar`` (2: the goal heading) to zero, and the sign
    (+1 / -1) of ``d phi_bar / d angle``.

    Turning in place does not move the centre, so ``alpha_bar`` and
    ``phi_bar`` both change by the turn (exactly from above, nearly under
    perspective); a few secant steps find the zero.
    """
    kw = dict(H_IO=H_IO, target_corners=target_corners, size=size, y_obj=y_obj)
    step = math.radians(step_deg)
    x0 = state_after_turn(angle=0.0, **kw)
    x1 = state_after_turn(angle=step, **kw)
    a0, a1 = 0.0, step
    f0, f1 = float(x0[component]), float(x1[component])
    for _ in range(8):
        if f1 == f0 or abs(f1) < 1e-10:
            break
        a0, a1 = a1, a1 - f1 * (a1 - a0) / (f1 - f0)
        f0, f1 = f1, float(state_after_turn(angle=a1, **kw)[component])
    slope = math.copysign(1.0, float(x1[2] - x0[2]))
    return a1, slope


def homography_after_zoom(*, H_IO, T_then, T_now) -> np.ndarray:
    """``H_IO`` seen at one zoom, re-expressed for another.

    ``T_then`` and ``T_now`` map the target image's pixels into the
    current image at the two times (``perception.fiducials``, for static
    points of the table plane), so ``T_now T_then^-1`` carries a pixel of
    a static point from the first image into the second.
    """
    return np.asarray(T_now, float) @ np.linalg.solve(
        np.asarray(T_then, float), np.asarray(H_IO, float)
    )


@dc.dataclass
class CoupleContacts:
    """Per arm (in the order given): the object point on the face where
    the pusher touches, and the inward push direction (unit)."""

    points: np.ndarray  # (2, 2)
    inward: np.ndarray  # (2, 2)
    sense: int

    def torques(self) -> np.ndarray:
        """Each push's torque about the centre per unit force."""
        p, d = self.points, self.inward
        return p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0]


def couple_contacts(
    *,
    H_IO,
    size,
    p_arms,
    sense: int,
    corner_margin: float,
    shift: float = 0.0,
    min_alignment: float = math.cos(math.radians(50.0)),
) -> CoupleContacts | None:
    """The two faces and points of a couple of ``sense`` (see module note).

    Args:
        H_IO: object-to-image homography of the current corners.
        size: the box's nominal (x, y) size (m).
        p_arms: ``(2, 2)`` image pixels of the two arms' markers.
        sense: +1 or -1 (object-frame counter-clockwise positive).
        corner_margin: distance (m) of the end point from the face's end.
        shift: how far the other point moves from the middle of its face
            towards the arms, as a fraction (``0 <= shift < 1``) of the end
            point's lever ``along - corner_margin`` (``along`` the face's
            half-length): it then reaches less far out, and the couple's
            lever (the distance between the two pushes' lines of action)
            is ``(1 - shift) (along - corner_margin)``.
        min_alignment: the smallest |cos| between the chosen box axis and
            the marker line (on the top face's plane); below it (the box
            turned ~45 deg to the arms) no pair of faces looks at the two
            arms: None.

    Returns:
        ``CoupleContacts`` or None.
    """
    if sense not in (1, -1):
        return None
    p_arms = np.asarray(p_arms, float)
    # The markers taken onto the top face's plane (metric, through H_IO):
    # they stand above it, at one height, so the line between them keeps
    # its direction there, while in the image an oblique head's
    # foreshortening bends the angles (wide seed 1016, 32 deg above the
    # table: the image chose the faces across the arms' line, and the
    # arms crossed on their way to them).
    H_OI = np.linalg.inv(H_IO)
    markers_obj = apply_homography(H=H_OI, p=p_arms)
    line = markers_obj[0] - markers_obj[1]
    line /= np.linalg.norm(line)
    half = 0.5 * np.asarray(size, float)
    k = int(np.argmax(np.abs(line)))
    cos = float(line[k])
    if abs(cos) < min_alignment:
        return None
    axis = np.eye(2)[k]
    # Outward normals: the first arm's face looks along +line.
    normals = [math.copysign(1.0, cos) * axis, -math.copysign(1.0, cos) * axis]
    # Towards the arms, in object coordinates.
    arms_obj = markers_obj.mean(axis=0)
    reach = half[k]  # distance of the face from the centre
    along = half[1 - k]  # half-length of the face
    points, inward = [], []
    for n in normals:
        t = np.array([-n[1], n[0]])  # torque of an inward push at s t: s
        rear = math.copysign(1.0, float(t @ arms_obj))
        # The end pusher near its face's end, the other at its middle
        # (or ``shift`` from it towards the arms, against the turn).
        lever = along - corner_margin
        s = sense * lever if rear == sense else rear * shift * lever
        points.append(reach * n + s * t)
        inward.append(-n)
    return CoupleContacts(
        points=np.array(points), inward=np.array(inward), sense=sense
    )
