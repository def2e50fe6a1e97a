"""Keeping the markers in the images on the moves over the box.

The waypoints of LIFT and ABOVE stand ``transit_height`` above the top
plane of the nominal reconstruction. From a far head with the rig's focal
lengths off by 5-10 % each, that reconstruction is not metric: a rise it
puts at 0.16 m took wide seed 1010's marker 0.25 m up after a move of the
head, out of the top of the image, and the episode ended with its
features lost. The images, not the reconstruction, say where the edge
is, so the guard reads them:

``keep_in_view`` ends an arm's LIFT or ABOVE segment where its marker
stands when the marker comes within ``EDGE_RADII`` of its own apparent
radii of an image's edge (either image, the point reprojected through
the nominal rig, which gives back the pixels it was triangulated from)
and the segment's end lies farther out. The move then goes on to the
next segment from there. DOWN, CONTACT and the touching phases are left
alone: they stand beside the box, which the setup keeps in view.
"""

import numpy as np

from push_servo.park.frame import Frame
from push_servo.park.motion import start_segment
from push_servo.park.phases import Phase, Setup, SupervisorState
from push_servo.stereo.rig import project_points

GUARDED = (Phase.LIFT, Phase.ABOVE)
"""The phases whose segments the guard ends."""
EDGE_RADII = 2.0
"""How near an image's edge (in the marker's apparent radii) a marker may
come on a guarded move: its disc and as much again, the band round it
that the detector reads (``tool_detection``)."""


def apparent_radius_px(*, rig, p_ClT, radius: float) -> float:
    """The marker's radius in pixels, the larger of the two images' (its
    depth in the left camera; the baseline is small against it)."""
    depth = max(float(np.asarray(p_ClT, float)[2]), 1e-3)
    return max(rig.K_l[0, 0], rig.K_r[0, 0]) * radius / depth


def leaves_view(*, uv, uv_end, size, margin: float, beyond: float) -> bool:
    """Whether a point at pixel ``uv``, within ``margin`` of an edge of an
    image of ``size`` (width, height), is headed for ``uv_end``, more than
    ``beyond`` pixels farther towards that edge."""
    for k in range(2):
        if uv[k] < margin and uv_end[k] < uv[k] - beyond:
            return True
        if uv[k] > size[k] - 1 - margin and uv_end[k] > uv[k] + beyond:
            return True
    return False


def near_edge_and_out(*, rig, p_ClT, end, size, radius: float) -> bool:
    """Whether the marker at ``p_ClT`` (nominal 3-D) is near an edge of
    either image and its segment's ``end`` lies farther out (by more than
    its apparent radius, so that a marker held where it stands is not
    held again)."""
    r_px = apparent_radius_px(rig=rig, p_ClT=p_ClT, radius=radius)
    here = project_points(rig=rig, p_ClQ=p_ClT)
    there = project_points(rig=rig, p_ClQ=end)
    return any(
        leaves_view(
            uv=uv,
            uv_end=uv_end,
            size=size,
            margin=EDGE_RADII * r_px,
            beyond=r_px,
        )
        for uv, uv_end in zip(here, there, strict=True)
    )


def keep_in_view(frame: Frame, state: SupervisorState, setup: Setup) -> None:
    """Ends each guarded segment whose marker is about to leave an image
    (module note); a no-op without the image size or the marker radius."""
    models = setup.models
    if (
        state.phase not in GUARDED
        or not models.image_size
        or models.marker_radius <= 0.0
    ):
        return
    for p, valid, arm in zip(
        frame.p_ClT, frame.markers_valid, state.arms, strict=True
    ):
        if not valid or state.clock >= arm.t0 + arm.T:
            continue
        if near_edge_and_out(
            rig=models.rig,
            p_ClT=p,
            end=arm.p1,
            size=models.image_size,
            radius=models.marker_radius,
        ):
            start_segment(
                arm,
                start=p,
                end=p,
                clock=state.clock,
                speed=None,
                min_time=setup.config.min_segment_time,
            )
