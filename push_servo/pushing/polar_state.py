"""Polar state of the pushed object from image (or world) vectors.

Implements P1 eq. (6): from the current mass centre ``G``, the target mass
centre ``G*`` and the object-fixed motion direction seen at the current and
target poses (``y`` and ``y*``), the state is

    rho   = ||G* - G||
    alpha = atan2((u x y)_z, u^T y),      u = (G* - G) / rho
    phi   = atan2((y* x y)_z, y*^T y)

The same formulas are used on the world plane (metres) and on the image
(pixels); P1 Proposition 1 relates the two by the bounded matrix ``T`` of
eq. (8).

Orientation convention. Every angle here is counter-clockwise positive *as
seen from above the table* (world ``+Z`` up), as in P1 Fig. 5. World-plane
coordinates ``(X, Y)`` are right-handed. Image pixel coordinates ``(u, v)``
have ``v`` pointing down; for a camera above the table looking down, the map
from the table to the pixels reverses orientation (the camera frame's
``x_C x y_C = z_C`` points *into* the table). We therefore flip ``v``
(``(u, v) -> (u, -v)``) before taking the cross products of eq. (6), so that
``alpha`` and ``phi`` measured in the image carry the same signs as in the
world (Proposition 1), and an angle that looks counter-clockwise on the
displayed image is positive. Functions that take image points have a
``y_down`` flag (default ``True``); pass ``y_down=False`` for right-handed
coordinates such as the world plane. A camera *below* a glass table would
need ``y_down=False`` on pixels; we do not support that case.

The object frame. The controller knows the four top-face corners of the box
in the image, ordered 0..3 counter-clockwise seen from above, corner 0 at
``(+x, +y)`` of the box. The homography ``H_IO`` from a canonical rectangle
(``canonical_corners``; by default the unit square centred at the origin) to
the image corners defines object-fixed coordinates: any object-fixed point
``p_O`` (on the top plane) maps into any image by ``H_IO``, and back by its
inverse. It needs no calibration: it is a plane-to-plane projective map
fitted to four point pairs. The mass centre is the image of the canonical
origin (the intersection of the image diagonals), which is exact under
perspective, unlike the mean of the corners. If the canonical rectangle has
the box's nominal size (object knowledge the controller may use), the
object coordinates are metric up to that size's error.

How ``y*`` is obtained. ``y`` is an object-fixed direction; its image at the
target pose is found by mapping points, not vectors: take ``G`` and the
point ``G + s*y`` on the current image top face, map both through the
homography ``H`` (current image -> target image, both images of the same
object plane, e.g. from ``cv2.findHomography`` on the ordered corners), and
take ``G* = H(G)``, ``y* = normalise(H(G + s*y) - H(G))``. Because a
homography maps lines to lines, the result does not depend on ``s`` and is
exact under perspective (the points lie on the object's top plane), with no
calibration. ``polar_state_from_corners`` does the same in one step by
mapping object-fixed points with the target corners' own homography, which
equals the composition ``H = H_IO* H_IO^-1``.
"""

import numpy as np


def cross_z(*, a, b):
    """Returns ``(a x b)_z = a_x b_y - a_y b_x`` for 2-vectors.

    Broadcasts over leading dimensions (arrays of shape ``(..., 2)``).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def signed_angle(*, a, b):
    """Angle from ``a`` to ``b``, ``atan2((a x b)_z, a^T b)``, in (-pi, pi].

    Right-handed 2-D coordinates; broadcasts over leading dimensions.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.arctan2(cross_z(a=a, b=b), np.sum(a * b, axis=-1))


def wrap_angle(*, angle):
    """Wraps angles to [-pi, pi)."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def flip_image_y(*, p):
    """Maps pixel coordinates ``(u, v)`` (v down) to ``(u, -v)`` and back.

    The map is its own inverse; it applies to points and to vectors.
    """
    q = np.array(p, dtype=float, copy=True)
    q[..., 1] = -q[..., 1]
    return q


def normalize(*, v):
    """Returns ``v / ||v||`` along the last axis."""
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def polar_state(*, G, G_star, y, y_star):
    """P1 eq. (6) in right-handed plane coordinates.

    Args:
        G: current mass centre, shape ``(..., 2)``.
        G_star: target mass centre, shape ``(..., 2)``.
        y: current motion direction (need not be unit), ``(..., 2)``.
        y_star: the same object-fixed direction at the target, ``(..., 2)``.

    Returns:
        ``(..., 3)`` array ``[rho, alpha, phi]``. At ``rho == 0`` the
        direction ``u`` is undefined and ``alpha`` is returned as 0.
    """
    G = np.asarray(G, dtype=float)
    d = np.asarray(G_star, dtype=float) - G
    rho = np.linalg.norm(d, axis=-1)
    alpha = np.where(rho > 0.0, signed_angle(a=d, b=y), 0.0)
    phi = signed_angle(a=y_star, b=y)
    return np.stack(np.broadcast_arrays(rho, alpha, phi), axis=-1)


def polar_state_image(*, G, G_star, y, y_star, y_down=True):
    """P1 eq. (6) on image points; see the module note on ``y_down``."""
    if y_down:
        G, G_star, y, y_star = (
            flip_image_y(p=q) for q in (G, G_star, y, y_star)
        )
    return polar_state(G=G, G_star=G_star, y=y, y_star=y_star)


def homography_from_points(*, src, dst):
    """Homography ``H`` with ``dst ~ H src`` from point pairs, in float64.

    Four pairs give the exact solution of the 8x8 direct linear transform
    with ``H[2, 2] = 1``; more pairs give the least-squares (SVD) DLT. This
    agrees with ``cv2.getPerspectiveTransform`` / ``cv2.findHomography``
    (method 0) and avoids their float32 inputs and call overhead.

    Args:
        src: ``(n, 2)`` source points, ``n >= 4``.
        dst: ``(n, 2)`` destination points.
    """
    src = np.asarray(src, dtype=float)
    dst = np.asarray(dst, dtype=float)
    n = src.shape[0]
    x, y = src[:, 0], src[:, 1]
    u, v = dst[:, 0], dst[:, 1]
    zero, one = np.zeros(n), np.ones(n)
    rows_u = np.stack([x, y, one, zero, zero, zero, -u * x, -u * y], axis=1)
    rows_v = np.stack([zero, zero, zero, x, y, one, -v * x, -v * y], axis=1)
    M = np.concatenate([rows_u, rows_v])
    b = np.concatenate([u, v])
    if n == 4:
        h = np.linalg.solve(M, b)
        return np.append(h, 1.0).reshape(3, 3)
    full = np.concatenate([M, -b[:, None]], axis=1)
    _, _, vt = np.linalg.svd(full)
    H = vt[-1].reshape(3, 3)
    return H / H[2, 2]


def apply_homography(*, H, p):
    """Maps points ``p`` (shape ``(..., 2)``) through the 3x3 ``H``."""
    p = np.asarray(p, dtype=float)
    ph = p @ H[:, :2].T + H[:, 2]
    return ph[..., :2] / ph[..., 2:3]


def homography_jacobian(*, H, p):
    """The 2x2 Jacobian ``d H(p) / d p`` at points ``p`` (``(..., 2)``)."""
    p = np.asarray(p, dtype=float)
    ph = p @ H[:, :2].T + H[:, 2]
    w = ph[..., 2:3, None]
    q = (ph[..., :2] / ph[..., 2:3])[..., :, None]
    return (H[:2, :2] - q * H[2, :2]) / w


def map_direction_with_homography(*, H, G, y, step=1.0):
    """Maps the point ``G`` and the direction ``y`` through ``H``.

    ``H`` maps the current image of the object's top plane to the target
    image (e.g. ``cv2.findHomography(corners, target_corners)``). The
    direction is mapped exactly by mapping the two points ``G`` and
    ``G + step * y`` (see the module note); ``step`` only needs to keep the
    second point on the visible side of the plane's horizon.

    Returns:
        ``(G_star, y_star)`` with ``y_star`` a unit vector, in the same
        pixel convention as the inputs.
    """
    G = np.asarray(G, dtype=float)
    y = normalize(v=y)
    G_star = apply_homography(H=H, p=G)
    ahead = apply_homography(H=H, p=G + step * y)
    return G_star, normalize(v=ahead - G_star)


def canonical_corners(*, size=(1.0, 1.0)):
    """Top-face corners in object-fixed coordinates, shape ``(4, 2)``.

    Order 0..3 counter-clockwise seen from above, corner 0 at ``(+x, +y)``:
    ``(+a, +b), (-a, +b), (-a, -b), (+a, -b)`` with ``(a, b) = size / 2``.
    The default is the unit square; pass the box's nominal ``(length along
    x, width along y)`` for metric object coordinates.
    """
    a, b = 0.5 * float(size[0]), 0.5 * float(size[1])
    return np.array([[a, b], [-a, b], [-a, -b], [a, -b]])


def object_homography(*, corners, size=(1.0, 1.0)):
    """``H_IO``: object-fixed top-face coordinates -> the image ``corners``.

    Args:
        corners: ``(4, 2)`` (or flat 8-vector) ordered image corners.
        size: the canonical rectangle, see ``canonical_corners``.
    """
    corners = np.asarray(corners, dtype=float).reshape(4, 2)
    return homography_from_points(src=canonical_corners(size=size), dst=corners)


def object_frame_in_image(*, H_IO, y_obj, step=None, origin=None):
    """Image mass centre and unit image direction of ``y_obj``.

    Args:
        H_IO: object -> image homography (``object_homography``).
        y_obj: object-fixed direction(s), shape ``(..., 2)``.
        step: object-frame distance to the second point; default 1e-3 of
            the unit of the object coordinates (any value is exact).
        origin: optional object-fixed point used instead of the centre
            (the returned ``G`` is then its image).

    Returns:
        ``(G, y)``: ``G`` shape ``(2,)``; ``y`` unit, shape ``(..., 2)``, in
        the pixel convention of ``H_IO``.
    """
    y_obj = normalize(v=y_obj)
    step = 1e-3 if step is None else step
    q = np.zeros(2) if origin is None else np.asarray(origin, float)
    G = apply_homography(H=H_IO, p=q)
    ahead = apply_homography(H=H_IO, p=q + step * y_obj)
    return G, normalize(v=ahead - G)


def polar_state_from_corners(
    *, corners, target_corners, y_obj, size=(1.0, 1.0), y_down=True
):
    """Image polar state ``[rho_bar, alpha_bar, phi_bar]`` (eq. 6).

    Args:
        corners: ``(4, 2)`` current ordered image corners (pixels).
        target_corners: ``(4, 2)`` ordered corners in the target image.
        y_obj: motion direction(s) in object-fixed coordinates (the frame of
            ``canonical_corners(size=size)``), shape ``(2,)`` or ``(n, 2)``
            for many candidate directions at once.
        size: the canonical rectangle; see ``canonical_corners``.
        y_down: the inputs are pixels with ``v`` down (see module note).

    Returns:
        ``(3,)`` or ``(n, 3)``: ``rho_bar`` in pixels, angles in radians.
    """
    H_IO = object_homography(corners=corners, size=size)
    H_IO_star = object_homography(corners=target_corners, size=size)
    G, y = object_frame_in_image(H_IO=H_IO, y_obj=y_obj)
    G_star, y_star = object_frame_in_image(H_IO=H_IO_star, y_obj=y_obj)
    return polar_state_image(
        G=G, G_star=G_star, y=y, y_star=y_star, y_down=y_down
    )
