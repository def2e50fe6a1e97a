"""Static fiducials and the zoom transfer of the target image.

With a zoom the camera's centre stays put and only its intrinsics change,
so the current image is a homography of the image at the old zoom, ``H =
K_now K_then^-1``, for every scene point at any depth (no calibration
needed: ``H`` is measured). Four static cyan discs on the table
(``models/fiducials``) give ``H`` from the target image to the current
image (``transfer_homography``); the target corners mapped by ``H`` are the
goal as the camera sees it now, and P1's image law keeps parking the box at
its true goal. A move of the head is no zoom: the discs then give the
table plane's homography, which carries the goal to within its parallax.

``detect_fiducials`` finds the discs (HSV band, connected components,
centroids) and orders them by angle about their mean, which a zoom keeps.
"""

import cv2
import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from push_servo.perception.sampling import image_rgb
from push_servo.perception.still_mean import still_mean

FIDUCIAL_HUE = (80, 100)
"""OpenCV hue band of the cyan discs (hue 90); the box's yellow (25) and
magenta (150) and the markers' green (60) and blue (120) are outside."""
NUM_FIDUCIALS = 4


def detect_fiducials(
    *, rgb: np.ndarray, min_area: int = 12, count: int = NUM_FIDUCIALS
) -> np.ndarray | None:
    """``(count, 2)`` disc centroids (px) ordered by angle about their mean,
    or None unless exactly ``count`` discs are seen."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(
        hsv,
        np.array([FIDUCIAL_HUE[0], 120, 60], np.uint8),
        np.array([FIDUCIAL_HUE[1], 255, 255], np.uint8),
    )
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask)
    blobs = [
        centroids[i]
        for i in range(1, n)
        if stats[i, cv2.CC_STAT_AREA] >= min_area
    ]
    if len(blobs) != count:
        return None
    return order_fiducials(points=np.asarray(blobs, float))


def order_fiducials(*, points: np.ndarray) -> np.ndarray:
    """The points (N, 2) ordered by their angle about their mean (the order
    a zoom keeps; ``detect_fiducials`` and the projected features use it)."""
    points = np.asarray(points, float)
    d = points - points.mean(axis=0)
    return points[np.argsort(np.arctan2(d[:, 1], d[:, 0]))]


ZOOM_FIT_PX = 1.5
"""The largest residual (px) of the zoom model on the fiducials that is
still a zoom (detection noise is a few tenths of a pixel). Beyond it the
view changed otherwise (the head moved) and ``transfer_homography`` takes
the table plane's homography."""


def zoom_transfer(*, target: np.ndarray, current: np.ndarray):
    """The zoom model's fit of target-image fiducials to the current image:
    ``(H, residual)``, the 3x3 map and its largest residual (px).

    A zoom of a camera with square pixels scales the image about the
    principal point, ``u' = s u + t``: three unknowns, fitted by least
    squares (four fiducials near one edge of the image would leave a
    general homography ill-conditioned where the box is).
    """
    target = np.asarray(target, float)
    current = np.asarray(current, float)
    n = len(target)
    A = np.zeros((2 * n, 3))
    A[0::2, 0], A[0::2, 1] = target[:, 0], 1.0
    A[1::2, 0], A[1::2, 2] = target[:, 1], 1.0
    b = current.reshape(-1)
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    s, tu, tv = x
    residual = float(np.linalg.norm((A @ x - b).reshape(-1, 2), axis=1).max())
    H = np.array([[s, 0.0, tu], [0.0, s, tv], [0.0, 0.0, 1.0]])
    return H, residual


def transfer_homography(*, target: np.ndarray, current: np.ndarray):
    """The 3x3 map of target-image points to the current image, fitted to
    the ordered fiducials: the zoom model (``zoom_transfer``) when it
    explains them to ``ZOOM_FIT_PX``, else the homography of the table
    plane that carries them (``cv2.findHomography``; a move of the head
    turns and tilts the image, which no zoom does). The plane's map is
    exact for a turn of the head and for points on the table; points above
    it (the box top) are off by their parallax, about f t h / z^2 for a
    shift t of the head, a height h and a depth z (1.2 px for 3 cm, 0.15 m
    and 1.5 m at f = 600 px).
    """
    current = np.asarray(current, float)
    # Ordered by angle about their mean, the discs keep their cyclic order
    # through a zoom or a move, but a turn of the image can move the first
    # one: the shift the zoom model explains best pairs them.
    H, residual, current = min(
        (
            (*zoom_transfer(target=target, current=shifted), shifted)
            for shifted in (
                np.roll(current, k, axis=0) for k in range(len(current))
            )
        ),
        key=lambda fit: fit[1],
    )
    if residual <= ZOOM_FIT_PX:
        return H
    plane, _ = cv2.findHomography(np.asarray(target, float), current, 0)
    if plane is None or not np.all(np.isfinite(plane)):
        return H
    return plane / plane[2, 2]


class TargetTransfer(LeafSystem):
    """The homography from the target image to the current image, measured
    on static fiducials (module docstring).

    .. pydrake_system::

        name: TargetTransfer
        input_ports:
        - image
        output_ports:
        - H_CT
        - fiducials_seen

    With ``pixels=True`` the fiducials come as pixels instead of an image
    (the projected features, ``perception.mode: projected``): the input
    ports are then ``fiducials`` (8: u0 v0 ... u3 v3, in the order of
    :func:`order_fiducials`) and ``fiducials_valid`` (1).

    ``H_CT`` is the row-major 3x3 homography (9) mapping a target-image
    pixel to the current image; the identity until the fiducials are seen,
    and the last measurement while they are hidden. ``fiducials_seen``
    (1) is 1 when the last update measured it, 0 when it holds an older
    one (after a move of the head that is the old view's). Updated once
    per frame (``period``, ``offset``), like the feature systems; the fit for
    both inputs is :func:`transfer_homography`, on the fiducials' mean over
    the frames they have stood still (``perception.still_mean``). Four
    fiducials fix a general homography exactly, so their pixel noise goes
    straight into it: with 0.3 px of noise the scale of the table plane's
    map after a head move jittered by 1-2 % from frame to frame (wide seed
    1007), and the supervisor's zoom following moved the arms' desired
    points by 5-7 cm with it.
    """

    def __init__(
        self,
        *,
        target_fiducials,
        period: float,
        offset: float,
        pixels: bool = False,
    ):
        super().__init__()
        self.set_name("target_transfer")
        self._target = np.asarray(target_fiducials, float).reshape(-1, 2)
        self._pixels = pixels
        if pixels:
            n = 2 * len(self._target)
            self._fiducials = self.DeclareVectorInputPort("fiducials", n)
            self._valid = self.DeclareVectorInputPort("fiducials_valid", 1)
        else:
            self.DeclareAbstractInputPort("image", Value(ImageRgba8U()))
        self._H = self.DeclareDiscreteState(np.eye(3).ravel())
        # The mean of the fiducials over the frames they have stood still,
        # and how many (0: none yet).
        n = len(self._target)
        self._mean = self.DeclareDiscreteState(np.zeros(2 * n + 1))
        self._seen = self.DeclareDiscreteState(1)
        self.DeclareStateOutputPort("H_CT", self._H)
        self.DeclareStateOutputPort("fiducials_seen", self._seen)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=offset, update=self._update
        )

    def _current(self, context) -> np.ndarray | None:
        if self._pixels:
            if self._valid.Eval(context)[0] < 0.5:
                return None
            return self._fiducials.Eval(context).reshape(-1, 2)
        rgb = image_rgb(port=self.get_input_port(), context=context)
        return None if rgb is None else detect_fiducials(rgb=rgb)

    def _update(self, context, discrete_state) -> EventStatus:
        current = self._current(context)
        discrete_state.get_mutable_vector(self._seen).SetFromVector(
            [float(current is not None)]
        )
        if current is not None:
            memory = context.get_discrete_state(self._mean).get_value()
            mean, count = still_mean(
                current=current,
                mean=memory[:-1].reshape(-1, 2),
                count=int(memory[-1]),
            )
            H = transfer_homography(target=self._target, current=mean)
            discrete_state.get_mutable_vector(self._H).SetFromVector(H.ravel())
            discrete_state.get_mutable_vector(self._mean).SetFromVector(
                np.append(mean.ravel(), count)
            )
        return EventStatus.Succeeded()
