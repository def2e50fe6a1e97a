"""The turn in place: heading error, sense and the couple's contacts."""

import math

import numpy as np
import pytest

from push_servo.pushing.box_rotation import (
    couple_contacts,
    heading_error,
    homography_after_zoom,
    rotated_point,
    state_after_turn,
    turn_since,
    turn_to_zero,
    turned_corners,
)
from push_servo.pushing.polar_state import (
    apply_homography,
    canonical_corners,
    object_frame_in_image,
)

SIZE = (0.40, 0.30)
# A projective view of the table plane (metres -> pixels, v down), not
# affine, and one that is (a camera looking straight down).
H_PROJECTIVE = np.array(
    [[520.0, 40.0, 320.0], [-30.0, -480.0, 240.0], [0.05, 0.3, 1.0]]
)
H_DOWN = np.array([[0.0, -600.0, 320.0], [-600.0, 0.0, 600.0], [0, 0, 1.0]])


def _pose_map(x, y, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def _corners(H_IW, pose):
    H_IO = H_IW @ _pose_map(*pose)
    return H_IO, apply_homography(H=H_IO, p=canonical_corners(size=SIZE))


def test_rotated_point_is_a_rotation_about_the_centre():
    p = np.array([0.2, 0.05])
    q = rotated_point(p_obj=p, angle=0.3)
    assert np.linalg.norm(q) == pytest.approx(np.linalg.norm(p))
    assert math.atan2(q[1], q[0]) - math.atan2(p[1], p[0]) == (
        pytest.approx(0.3)
    )


@pytest.mark.parametrize("H_IW", [H_PROJECTIVE, H_DOWN])
def test_turned_corners_are_the_image_of_the_turned_box(H_IW):
    pose = (0.6, 0.05, 1.9)
    H_IO, _ = _corners(H_IW, pose)
    dut = turned_corners(H_IO=H_IO, size=SIZE, angle=0.25)
    _, expected = _corners(H_IW, (0.6, 0.05, 1.9 + 0.25))
    np.testing.assert_allclose(dut, expected, atol=1e-9)


def test_heading_error_is_the_yaw_error_seen_from_above():
    """Looking straight down, |phi_bar| is the yaw error exactly."""
    _, target = _corners(H_DOWN, (0.74, 0.0, math.pi / 2))
    for dyaw in (-0.5, -0.1, 0.2, 0.6):
        _, corners = _corners(H_DOWN, (0.6, 0.04, math.pi / 2 + dyaw))
        dut = heading_error(corners=corners, target_corners=target, size=SIZE)
        assert abs(dut) == pytest.approx(abs(dyaw), abs=1e-9)


@pytest.mark.parametrize("H_IW", [H_PROJECTIVE, H_DOWN])
@pytest.mark.parametrize("dyaw", [-0.6, -0.2, 0.15, 0.5])
def test_turn_to_zero_finds_the_heading_and_the_facing_turns(H_IW, dyaw):
    """The turn to the goal heading undoes the yaw error (exactly from
    above); the turn to face the goal zeroes alpha_bar (a numeric check of
    the secant solve) in any view, a mirrored one included."""
    y_obj = np.array([0.05, 1.0]) / math.hypot(0.05, 1.0)
    _, target = _corners(H_IW, (0.74, 0.0, math.pi / 2))
    H_IO, _ = _corners(H_IW, (0.6, 0.04, math.pi / 2 + dyaw))
    kw = dict(H_IO=H_IO, target_corners=target, size=SIZE, y_obj=y_obj)
    heading, slope = turn_to_zero(component=2, **kw)
    if H_IW is H_DOWN:
        assert heading == pytest.approx(-dyaw, abs=1e-6)
    assert state_after_turn(angle=heading, **kw)[2] == pytest.approx(
        0.0, abs=1e-6
    )
    facing, _ = turn_to_zero(component=1, **kw)
    assert state_after_turn(angle=facing, **kw)[1] == pytest.approx(
        0.0, abs=1e-6
    )
    # The slope's sign: phi_bar grows with the turn as it says.
    x0 = state_after_turn(angle=0.0, **kw)
    x1 = state_after_turn(angle=0.05, **kw)
    assert (x1[2] - x0[2]) * slope > 0.0


def _arms_view(yaw):
    """A box at the campaign's typical start, seen from above, and the
    pixels of two markers at the arms' home positions."""
    H_IO, _ = _corners(H_DOWN, (0.58, -0.03, yaw))
    p_arms = apply_homography(
        H=H_DOWN, p=np.array([[0.42, 0.32], [0.42, -0.32]])
    )
    return H_IO, p_arms


def _couple(*, H_IO, p_arms, sense):
    """``couple_contacts`` of the box of SIZE, 4 cm from the face ends."""
    return couple_contacts(
        H_IO=H_IO, size=SIZE, p_arms=p_arms, sense=sense, corner_margin=0.04
    )


@pytest.mark.parametrize("sense", [1, -1])
@pytest.mark.parametrize("dyaw_deg", [-35.0, 0.0, 30.0])
def test_couple_is_a_pure_torque_from_faces_facing_the_arms(sense, dyaw_deg):
    yaw = math.radians(90.0 + dyaw_deg)
    H_IO, p_arms = _arms_view(yaw)
    dut = _couple(H_IO=H_IO, p_arms=p_arms, sense=sense)
    assert dut is not None
    # Equal and opposite pushes: no net force; both torques of the sense.
    np.testing.assert_allclose(dut.inward.sum(axis=0), 0.0, atol=1e-12)
    torques = dut.torques()
    assert np.all(torques * sense >= 0.0)
    assert abs(torques.sum()) == pytest.approx(0.15 - 0.04)
    # Each point lies on a face, and each arm's face looks towards it.
    X_WO = _pose_map(0.58, -0.03, yaw)
    for k in range(2):
        p, n = dut.points[k], -dut.inward[k]
        assert np.max(np.abs(p) - 0.5 * np.asarray(SIZE)) == pytest.approx(0)
        n_W = X_WO[:2, :2] @ n
        centre_to_arm = np.array([0.42, (0.32, -0.32)[k]]) - X_WO[:2, 2]
        assert n_W @ centre_to_arm > 0.0
    # The end pusher is at the end of its face nearer the arms (the
    # home markers' midpoint), the other at the middle of its face.
    end = int(np.argmax(np.abs(torques)))

    def middle(k):
        n = -dut.inward[k]
        return n * (dut.points[k] @ n)

    def to_W(p):
        return X_WO[:2, :2] @ p + X_WO[:2, 2]

    arms = np.array([0.42, 0.0])
    assert np.linalg.norm(to_W(dut.points[end]) - arms) < np.linalg.norm(
        to_W(middle(end)) - arms
    )
    np.testing.assert_allclose(dut.points[1 - end], middle(1 - end))


def test_no_couple_when_the_box_is_diagonal_to_the_arms():
    H_IO, p_arms = _arms_view(math.radians(90.0 + 45.0))
    dut = couple_contacts(
        H_IO=H_IO,
        size=SIZE,
        p_arms=p_arms,
        sense=1,
        corner_margin=0.04,
        min_alignment=math.cos(math.radians(40.0)),
    )
    assert dut is None


def test_homography_after_zoom_follows_the_zoomed_camera():
    """A zoom by k about the principal point c maps image pixels by
    Z = [[k, 0, (1 - k) c]]; the transfers of the target image before and
    after differ by it, and the re-expressed homography is the zoomed
    camera's view of the same (static) box."""
    c = np.array([320.0, 240.0])

    def zoom(k):
        return np.array(
            [[k, 0, (1 - k) * c[0]], [0, k, (1 - k) * c[1]], [0, 0, 1.0]]
        )

    pose = (0.6, 0.04, 1.8)
    H_IO, _ = _corners(H_PROJECTIVE, pose)
    T_then = zoom(1.05)
    T_now = zoom(1.2)
    dut = homography_after_zoom(H_IO=H_IO, T_then=T_then, T_now=T_now)
    q = canonical_corners(size=SIZE)
    seen_now = apply_homography(
        H=zoom(1.2 / 1.05), p=apply_homography(H=H_IO, p=q)
    )
    np.testing.assert_allclose(apply_homography(H=dut, p=q), seen_now)


# A camera 37 deg above the table, 2.3 m from the box (f = 1500 px): the
# view of wide seed 1015, where the image angle is far from metric.
def _oblique_H_IW():
    elevation = math.radians(37.0)
    distance, f = 2.3, 1500.0
    # Camera axes in the world: x along -y_W, z (forward) looking down at
    # the box from the +x side at ``elevation``.
    z = np.array([-math.cos(elevation), 0.0, -math.sin(elevation)])
    x = np.array([0.0, -1.0, 0.0])
    y = np.cross(z, x)
    R_CW = np.vstack([x, y, z])
    p_W_box = np.array([0.5, 0.0, 0.0])
    p_WC = p_W_box - distance * z
    K = np.array([[f, 0, 512.0], [0, f, 384.0], [0, 0, 1.0]])
    # Points (x, y, 0) of the table: columns x, y and the origin.
    M = np.column_stack([R_CW[:, 0], R_CW[:, 1], -R_CW @ p_WC])
    return K @ M


@pytest.mark.parametrize("H_IW", [H_PROJECTIVE, H_DOWN, _oblique_H_IW()])
@pytest.mark.parametrize("turn_deg", [-36.0, 5.0, 27.2])
def test_turn_since_is_the_turn_of_the_box_in_any_view(H_IW, turn_deg):
    """The box turned (and shifted by 2 cm, as a couple leaves it) gives
    back its turn to 1e-9 from the two homographies alone, however
    oblique the view."""
    pose = (0.5, 0.02, math.radians(-24.3))
    H_then, _ = _corners(H_IW, pose)
    turned = (0.51, 0.035, pose[2] + math.radians(turn_deg))
    _, corners = _corners(H_IW, turned)
    dut = turn_since(H_then=H_then, corners=corners, size=SIZE)
    assert math.degrees(dut) == pytest.approx(turn_deg, abs=1e-9)


def test_the_image_heading_is_no_measure_of_a_turn_in_an_oblique_view():
    """Why the turn is measured by ``turn_since``: in the oblique view a
    36 deg turn changes ``phi_bar`` by degrees less or more."""
    H_IW = _oblique_H_IW()
    pose = (0.5, 0.02, math.radians(-24.3))
    _, target = _corners(H_IW, (0.6, 0.1, math.radians(-37.2)))
    _, before = _corners(H_IW, pose)
    _, after = _corners(H_IW, (pose[0], pose[1], pose[2] - math.radians(36)))
    change = heading_error(
        corners=after, target_corners=target, size=SIZE
    ) - heading_error(corners=before, target_corners=target, size=SIZE)
    assert abs(abs(math.degrees(change)) - 36.0) > 3.0


def _view_from(*, elevation_deg, azimuth_deg):
    """The table's image (metres -> pixels) from a camera 2.4 m from the
    point (0.5, 0) of the table, ``elevation_deg`` above it, at
    ``azimuth_deg`` about the vertical (0: on the +x side), f = 1100 px."""
    elevation = math.radians(elevation_deg)
    azimuth = math.radians(azimuth_deg)
    back = np.array([math.cos(azimuth), math.sin(azimuth)])
    z = -np.array([*(math.cos(elevation) * back), math.sin(elevation)])
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    R_CW = np.vstack([x, np.cross(z, x), z])
    p_WC = np.array([0.5, 0.0, 0.0]) - 2.4 * z
    K = np.array([[1100.0, 0, 320.0], [0, 1100.0, 240.0], [0, 0, 1.0]])
    return K @ np.column_stack([R_CW[:, 0], R_CW[:, 1], -R_CW @ p_WC])


@pytest.mark.parametrize("yaw_deg", [30.0, 40.0, 120.0, 130.0])
def test_the_couple_takes_the_faces_along_the_arms_line_in_any_view(yaw_deg):
    """The faces of the couple are those across the box axis most nearly
    along the line between the arms' markers on the table (metric),
    however oblique the view: from 32 deg above the table at -53 deg of
    azimuth (wide seed 1016's head) the image angles pick the other axis
    at these headings (checked here), which sent the arms across each
    other's path."""
    H_IW = _view_from(elevation_deg=32.0, azimuth_deg=-53.0)
    yaw = math.radians(yaw_deg)
    H_IO, _ = _corners(H_IW, (0.5, 0.0, yaw))
    arms_W = np.array([[0.2, 0.3], [0.2, -0.3]])  # a line along y_W
    p_arms = apply_homography(H=H_IW, p=arms_W)
    # The box axis nearest the arms' line on the table, and in the image.
    axes_W = np.array([[math.cos(yaw), math.sin(yaw)]])
    axes_W = np.vstack([axes_W, [-math.sin(yaw), math.cos(yaw)]])
    line_W = (arms_W[0] - arms_W[1]) / 0.6
    metric = int(np.argmax(np.abs(axes_W @ line_W)))
    line = (p_arms[0] - p_arms[1]) / np.linalg.norm(p_arms[0] - p_arms[1])
    image = int(
        np.argmax(
            [
                abs(object_frame_in_image(H_IO=H_IO, y_obj=a)[1] @ line)
                for a in np.eye(2)
            ]
        )
    )
    assert image != metric
    for sense in (1, -1):
        dut = _couple(H_IO=H_IO, p_arms=p_arms, sense=sense)
        assert dut is not None
        # Both pushes along the metric axis, each arm's face towards it.
        for k in range(2):
            assert abs(dut.inward[k][metric]) == pytest.approx(1.0)
            n_W = -dut.inward[k] @ axes_W
            assert n_W @ (arms_W[k] - [0.5, 0.0]) > 0.0


@pytest.mark.parametrize("sense", [1, -1])
def test_a_shifted_couple_keeps_its_sense_with_the_lever_it_says(sense):
    # The middle contact moved towards the arms by half the lever: still
    # a pure couple of the sense, with half the lever (0.15 - 0.04 m),
    # and the moved point nearer the arms than the middle of its face.
    H_IO, p_arms = _arms_view(math.radians(100.0))
    whole = _couple(H_IO=H_IO, p_arms=p_arms, sense=sense)
    dut = couple_contacts(
        H_IO=H_IO,
        size=SIZE,
        p_arms=p_arms,
        sense=sense,
        corner_margin=0.04,
        shift=0.5,
    )
    np.testing.assert_allclose(dut.inward, whole.inward)
    np.testing.assert_allclose(dut.inward.sum(axis=0), 0.0, atol=1e-12)
    torques = dut.torques()
    assert torques.sum() * sense == pytest.approx(0.5 * (0.15 - 0.04))
    end = int(np.argmax(np.abs(whole.torques())))
    np.testing.assert_allclose(dut.points[end], whole.points[end])
    X_WO = _pose_map(0.58, -0.03, math.radians(100.0))
    arms = np.array([0.42, 0.0])

    def from_arms(p):
        return np.linalg.norm(X_WO[:2, :2] @ p + X_WO[:2, 2] - arms)

    moved = dut.points[1 - end] - whole.points[1 - end]
    assert np.linalg.norm(moved) == pytest.approx(0.5 * (0.15 - 0.04))
    assert from_arms(dut.points[1 - end]) < from_arms(whole.points[1 - end])
