"""``Frame``: every input of one supervisor update, as the steps read it."""

import dataclasses as dc
import functools
import math

import numpy as np

from push_servo.control.arm_clearance import STOP
from push_servo.pushing.polar_state import object_homography


@dc.dataclass
class Frame:
    """Every input of one update (pixels of the left image unless named).

    ``markers``, ``markers_valid`` and ``p_ClT`` (the controllers'
    triangulated markers, nominal 3-D) are per arm, in the supervisor's
    arm order; ``tool_velocity`` per pushing point (left, right), from
    ``PusherAllocation``. ``box_size`` is the box's nominal top-face
    size, the metric object coordinates of ``H_IO``. ``transfer`` is the
    target transfer ``H_CT`` (None when no fiducials are seen in the
    target image). ``markers_seen``: whether an image sees each marker now
    (a valid marker that none sees is predicted, the blind fix of
    ``StereoVisualSpace``); None: as ``markers_valid``. ``bases``: each
    arm's base as its servo estimates it (``park.reach.ArmBase``), None
    when the supervisor is not given them (then no reach test).
    ``clearance``: how near the arms are to each other (m,
    ``control.arm_clearance``; inf when not given); ``closing``: each
    arm's share of the speed at which it shrinks (m/s; zeros when not
    given). ``transfer_fresh``:
    whether ``transfer`` was measured at the last frame (the fiducials
    seen), not held from an older one.
    """

    t: float
    corners_left: np.ndarray
    corners_right: np.ndarray
    box_valid: tuple[bool, bool]
    markers: np.ndarray
    markers_valid: tuple[bool, ...]
    p_ClT: np.ndarray
    polar_state: np.ndarray
    object_velocity: np.ndarray
    object_frame: np.ndarray
    tool_velocity: np.ndarray
    box_size: tuple[float, float]
    transfer: np.ndarray | None = None
    markers_seen: tuple[bool, ...] | None = None
    bases: tuple | None = None
    clearance: float = math.inf
    transfer_fresh: bool = True
    closing: tuple[float, float] = (0.0, 0.0)

    @property
    def arms_too_near(self) -> bool:
        """Whether the arms are nearer to each other than a move in contact
        may bring them (``arm_clearance.STOP``)."""
        return self.clearance < STOP

    @property
    def seen_markers(self) -> tuple[bool, ...]:
        """Whether an image sees each marker now (not only predicted)."""
        if self.markers_seen is None:
            return self.markers_valid
        return self.markers_seen

    @property
    def features_ok(self) -> bool:
        """The box in the left image and every marker's point known (in
        both images, or in one for a while: ``StereoVisualSpace``): what a
        push, a turn or a move needs (P1's law is monocular)."""
        return self.box_valid[0] and all(self.markers_valid)

    @property
    def stereo_box_ok(self) -> bool:
        """``features_ok`` and the box in the right image too: what a plan
        needs (it fits the top plane from both images)."""
        return self.features_ok and all(self.box_valid)

    @functools.cached_property
    def H_IO(self) -> np.ndarray:
        """The top face's homography (metric object -> left image)."""
        return object_homography(corners=self.corners_left, size=self.box_size)

    @property
    def zoom(self) -> float:
        """The image scale of the target transfer (1 without one)."""
        return transfer_zoom(self.transfer)

    @property
    def zoom_only(self) -> bool:
        """Whether the target transfer is a zoom's (scale and shift; no
        transfer counts as one): after a move of the head it is the table
        plane's homography, whose scale is no zoom to follow."""
        H = self.transfer
        if H is None:
            return True
        H = np.asarray(H, float)
        return bool(
            H[0, 1] == 0.0
            and H[1, 0] == 0.0
            and H[2, 0] == 0.0
            and H[2, 1] == 0.0
            and H[0, 0] == H[1, 1]
        )

    def heading(self) -> float:
        """The image heading of the box's motion axis ``y`` (rad,
        counter-clockwise seen from above, as ``omega``)."""
        y = self.object_frame[2:4]
        return math.atan2(-y[1], y[0])


def transfer_zoom(H_CT) -> float:
    """The image scale of a target transfer (1 for None)."""
    if H_CT is None:
        return 1.0
    return math.sqrt(abs(np.linalg.det(H_CT[:2, :2]))) / H_CT[2, 2]
