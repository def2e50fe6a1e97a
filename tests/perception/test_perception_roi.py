"""Search windows: the detectors in a window around the last detection
give the full frame's result, and fall back to the full frame when the
window cannot hold it. On rendered frames (sequences of small box and arm
motions, and jumps), with the plain functions and with the systems the
Drake way (dut, FixValue, the periodic update, Eval)."""

import numpy as np
import pytest
from perception_test_helpers import box_poses, make_rig
from pydrake.systems.sensors import ImageRgba8U

import push_servo.perception.box_features as box_features_module
import push_servo.perception.tool_features as tool_features_module
from push_servo.images import as_rgb
from push_servo.perception import roi
from push_servo.perception.box_detection import (
    BoxDetectionParams,
    box_search_window,
    detect_box_top,
)
from push_servo.perception.box_features import BoxFeatures
from push_servo.perception.box_region import morphology_radius
from push_servo.perception.tool_detection import (
    detect_markers,
    marker_search_window,
)
from push_servo.perception.tool_features import ToolFeatures

ARMS = ("iiwa_left", "iiwa_right")
SIZE = (640, 480)
MOTION = roi.DEFAULT_MOTION_PX


def update(dut, context):
    """Runs the periodic discrete update once (as the Simulator would)."""
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))


def black_image(width=640, height=480):
    image = ImageRgba8U(width, height)
    image.mutable_data[:, :, 3] = 255
    return image


def pose_arms(rig, *, dq):
    """Both arms at q0 with joints 1 and 2 turned by dq and dq / 2 (the
    markers move sideways in the image, about 220 px per rad)."""
    for arm in rig.arms:
        q = np.array(arm.config.q0, float)
        q[0] += dq
        q[1] += dq / 2
        rig.set_arm_positions(name=arm.config.name, q=q)


@pytest.fixture(scope="module")
def sequences():
    """Rendered sequences, (head, camera) -> [(image, rgb)]: the box walks
    a few mm and turns a degree per frame, the arms turn 0.02 rad per
    frame; every 8th frame the box jumps to a new pose and the arms back
    by 0.3 rad (beyond the windows)."""
    out = {}
    for head, seed in (("default", 3), ("side", 4)):
        rig = make_rig(head=head)
        rng = np.random.default_rng(seed)
        jumps = box_poses(n=3, seed=seed)
        frames = {"left": [], "right": []}
        pose, dq = np.array(jumps[0]), 0.0
        for k in range(24):
            if k and k % 8 == 0:
                pose, dq = np.array(jumps[k // 8]), dq - 0.3
            else:
                pose = pose + [*rng.normal(0, 0.003, 2), rng.normal(0, 1.0)]
                dq += 0.02
            rig.set_box(xy_yaw=list(map(float, pose)))
            pose_arms(rig, dq=dq)
            for camera in frames:
                image = rig.render(camera=camera)
                copy = type(image)(image.width(), image.height())
                copy.mutable_data[:] = image.data
                frames[camera].append((copy, as_rgb(np.asarray(copy.data))))
        for camera, rows in frames.items():
            out[head, camera] = rows
    return out


def assert_same_box(windowed, full):
    assert windowed.valid == full.valid
    assert windowed.reason == full.reason
    np.testing.assert_allclose(
        windowed.corners, full.corners, rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(
        windowed.centroid, full.centroid, rtol=0, atol=1e-9
    )
    assert windowed.bounds == full.bounds


def assert_same_marker(windowed, full):
    assert windowed.valid == full.valid
    assert windowed.reason == full.reason
    np.testing.assert_allclose(windowed.centre, full.centre, rtol=0, atol=1e-9)
    assert windowed.bounds == full.bounds


def test_box_window_equals_full_frame(sequences):
    searched = []
    for rows in sequences.values():
        previous = None
        for _, rgb in rows:
            full = detect_box_top(rgb=rgb)
            window = None
            if previous is not None and previous.valid:
                window = box_search_window(
                    bounds=previous.bounds,
                    motion_px=MOTION,
                    image_size=SIZE,
                    params=BoxDetectionParams(),
                )
            windowed = detect_box_top(rgb=rgb, roi=window)
            assert_same_box(windowed, full)
            assert full.searched == "full"
            searched.append((window is not None, windowed.searched))
            previous = full
    with_window = [s for w, s in searched if w]
    # Most frames follow a small motion: found in the window; the jumps
    # fall back to the full frame.
    assert with_window.count("window") >= 0.8 * len(with_window)
    assert "full" in with_window


def test_markers_window_equal_full_frame(sequences):
    searched = []
    for rows in sequences.values():
        previous = {}
        for _, rgb in rows:
            full = detect_markers(rgb=rgb)
            rois = {
                name: marker_search_window(
                    bounds=d.bounds, motion_px=MOTION, image_size=SIZE
                )
                for name, d in previous.items()
                if d.valid
            }
            windowed = detect_markers(rgb=rgb, rois=rois)
            for name in ARMS:
                assert_same_marker(windowed[name], full[name])
                if name in rois:
                    searched.append(windowed[name].searched)
            previous = full
    assert searched.count("window") >= 0.7 * len(searched)
    assert "full" in searched  # The jumps.


def test_box_window_that_cuts_the_top_falls_back(sequences):
    _, rgb = sequences["default", "left"][0]
    full = detect_box_top(rgb=rgb)
    assert full.valid
    x0, y0, x1, y1 = full.bounds
    # Windows through the top, across it, a few pixels in from an edge.
    band = morphology_radius(params=BoxDetectionParams()) + 1
    cuts = [
        (x0, y0, (x0 + x1) // 2, y1),
        (x0 - 30, y0 - 30, x1 + 30, (y0 + y1) // 2),
        (x0 + 4, y0 - 30, x1 + 30, y1 + 30),
        (x0 - 30, y0 - 30, x1 + 30, y1 - 4),
        # Around the top but within the clean-up's reach of it: without
        # the fall-back, valid with corners off by 1e-3 px (the closing
        # reads the window's edge as the top's).
        (x0, y0, x1, y1),
        (x0 - 1, y0 - 1, x1 + 1, y1 + 1),
    ]
    for window in cuts:
        window = tuple(int(v) for v in window)
        windowed = detect_box_top(rgb=rgb, roi=window)
        assert windowed.searched == "full", window
        assert_same_box(windowed, full)
    # Clear by the band: found in the window.
    window = (x0 - band, y0 - band, x1 + band, y1 + band)
    windowed = detect_box_top(rgb=rgb, roi=tuple(int(v) for v in window))
    assert windowed.searched == "window"
    assert_same_box(windowed, full)
    # A window away from the box: nothing there, the full frame finds it.
    windowed = detect_box_top(rgb=rgb, roi=(0, 0, 60, 60))
    assert windowed.searched == "full"
    assert_same_box(windowed, full)


def test_marker_window_that_cuts_the_blob_falls_back(sequences):
    _, rgb = sequences["default", "left"][0]
    full = detect_markers(rgb=rgb)
    name = ARMS[0]
    x0, y0, x1, y1 = full[name].bounds
    window = (x0, y0 - 20, (x0 + x1) // 2, y1 + 20)
    windowed = detect_markers(rgb=rgb, rois={name: window})
    assert windowed[name].searched == "full"
    assert_same_marker(windowed[name], full[name])
    assert windowed[ARMS[1]].searched == "full"  # No window given.


def test_box_at_the_image_border_uses_the_image_border():
    # The box moves towards the image's right border and across it, each
    # frame searched in the window of the previous one: the window is
    # clipped to the image, and the border rules are the full frame's.
    rig = make_rig(head="default")
    pose_arms(rig, dq=0.0)
    previous, seen = None, []
    for y in np.arange(0.52, 0.62, 0.01):
        rig.set_box(xy_yaw=[0.55, float(y), 10.0])
        rgb = rig.render_rgb()
        full = detect_box_top(rgb=rgb)
        window = None
        if previous is not None and previous.valid:
            window = box_search_window(
                bounds=previous.bounds,
                motion_px=MOTION,
                image_size=SIZE,
                params=BoxDetectionParams(),
            )
        windowed = detect_box_top(rgb=rgb, roi=window)
        assert_same_box(windowed, full)
        if window is not None:
            seen.append((window[2] == SIZE[0], windowed.searched, full.reason))
        previous = full
    assert (True, "window", "") in seen
    assert (True, "full", "top region touches the image border") in seen


def box_dut_with_record(monkeypatch):
    """A BoxFeatures whose detector calls are recorded: (roi, result)."""
    calls = []
    real = box_features_module.detect_box_top

    def recording(**kwargs):
        detection = real(**kwargs)
        calls.append((kwargs.get("roi"), detection))
        return detection

    monkeypatch.setattr(box_features_module, "detect_box_top", recording)
    return BoxFeatures(), calls


def box_outputs(dut, context):
    return (
        dut.GetOutputPort("corners").Eval(context).copy(),
        dut.GetOutputPort("centroid").Eval(context).copy(),
        dut.GetOutputPort("valid").Eval(context)[0],
    )


def test_box_features_follow_the_box_in_a_window(sequences, monkeypatch):
    dut, calls = box_dut_with_record(monkeypatch)
    context = dut.CreateDefaultContext()
    bounds = dut.bounds_state_index()
    np.testing.assert_array_equal(
        context.get_discrete_state(bounds).get_value(), roi.EMPTY_BOUNDS
    )
    for image, rgb in sequences["side", "right"][:8]:
        dut.get_input_port().FixValue(context, image)
        update(dut, context)
        full = detect_box_top(rgb=rgb)
        assert full.valid
        corners, centroid, valid = box_outputs(dut, context)
        np.testing.assert_allclose(corners, full.corners.ravel(), atol=1e-9)
        np.testing.assert_allclose(centroid, full.centroid, atol=1e-9)
        assert valid == 1.0
        np.testing.assert_array_equal(
            context.get_discrete_state(bounds).get_value(), full.bounds
        )
    assert calls[0][0] is None  # No previous detection: the full frame.
    assert all(window is not None for window, _ in calls[1:])
    assert all(d.searched == "window" for _, d in calls[1:])


def test_box_features_fall_back_when_the_box_jumped(sequences, monkeypatch):
    dut, calls = box_dut_with_record(monkeypatch)
    context = dut.CreateDefaultContext()
    rows = sequences["default", "left"]
    for image, _ in (rows[7], rows[8]):  # The box jumps at frame 8.
        dut.get_input_port().FixValue(context, image)
        update(dut, context)
    full = detect_box_top(rgb=rows[8][1])
    assert full.valid
    window, detection = calls[-1]
    assert window is not None
    assert not roi.contains(outer=window, inner=full.bounds)
    assert detection.searched == "full"
    corners, centroid, valid = box_outputs(dut, context)
    np.testing.assert_allclose(corners, full.corners.ravel(), atol=1e-9)
    np.testing.assert_allclose(centroid, full.centroid, atol=1e-9)
    assert valid == 1.0


def test_box_features_after_an_invalid_frame(sequences, monkeypatch):
    # Hold: an invalid frame keeps the last corners with valid 0 and
    # clears the bounds; the next frame is searched whole.
    dut, calls = box_dut_with_record(monkeypatch)
    context = dut.CreateDefaultContext()
    image, rgb = sequences["default", "left"][2]
    dut.get_input_port().FixValue(context, image)
    update(dut, context)
    held = box_outputs(dut, context)
    assert held[2] == 1.0
    dut.get_input_port().FixValue(context, black_image())
    update(dut, context)
    assert calls[-1][0] is not None  # Searched in the window, then whole.
    assert not calls[-1][1].valid
    corners, centroid, valid = box_outputs(dut, context)
    assert valid == 0.0
    np.testing.assert_array_equal(corners, held[0])
    np.testing.assert_array_equal(centroid, held[1])
    np.testing.assert_array_equal(
        context.get_discrete_state(dut.bounds_state_index()).get_value(),
        roi.EMPTY_BOUNDS,
    )
    dut.get_input_port().FixValue(context, image)
    update(dut, context)
    assert calls[-1][0] is None
    full = detect_box_top(rgb=rgb)
    corners, centroid, valid = box_outputs(dut, context)
    np.testing.assert_allclose(corners, full.corners.ravel(), atol=1e-9)
    assert valid == 1.0


def test_box_features_window_lives_in_the_context(sequences):
    # A copy of the context carries the window; a context with the full
    # frame (max_motion_px None) gives the same outputs.
    rows = sequences["default", "right"]
    dut = BoxFeatures()
    whole = BoxFeatures(max_motion_px=None)
    context = dut.CreateDefaultContext()
    reference = whole.CreateDefaultContext()
    dut.get_input_port().FixValue(context, rows[0][0])
    update(dut, context)
    copy = context.Clone()
    for dut_context in (context, copy):
        dut.get_input_port().FixValue(dut_context, rows[1][0])
        update(dut, dut_context)
    for image, _ in rows[:2]:
        whole.get_input_port().FixValue(reference, image)
        update(whole, reference)
    for name in ("corners", "centroid", "valid"):
        a = dut.GetOutputPort(name).Eval(context)
        np.testing.assert_array_equal(dut.GetOutputPort(name).Eval(copy), a)
        np.testing.assert_allclose(
            whole.GetOutputPort(name).Eval(reference), a, atol=1e-9
        )


def test_tool_features_windows(sequences, monkeypatch):
    calls = []
    real = tool_features_module.detect_markers

    def recording(**kwargs):
        detections = real(**kwargs)
        calls.append((kwargs.get("rois"), detections))
        return detections

    monkeypatch.setattr(tool_features_module, "detect_markers", recording)
    dut = ToolFeatures()
    context = dut.CreateDefaultContext()
    rows = sequences["side", "left"]
    for k, (image, rgb) in enumerate(rows[4:12], start=4):
        dut.get_input_port().FixValue(context, image)
        update(dut, context)
        full = detect_markers(rgb=rgb)
        rois, detections = calls[-1]
        for name in ARMS:
            assert full[name].valid
            np.testing.assert_allclose(
                dut.GetOutputPort(f"{name}_marker").Eval(context),
                full[name].centre,
                atol=1e-9,
            )
            assert (
                dut.GetOutputPort(f"{name}_marker_valid").Eval(context)[0]
                == 1.0
            )
            np.testing.assert_array_equal(
                context.get_discrete_state(
                    dut.bounds_state_index(name)
                ).get_value(),
                full[name].bounds,
            )
            if k == 4:
                assert rois[name] is None
            elif k == 8:  # The arms jumped: the full frame.
                assert rois[name] is not None
                assert detections[name].searched == "full"
            else:
                assert detections[name].searched == "window"
    # A black frame: held positions, valid 0, windows cleared.
    held = {
        name: dut.GetOutputPort(f"{name}_marker").Eval(context).copy()
        for name in ARMS
    }
    dut.get_input_port().FixValue(context, black_image())
    update(dut, context)
    for name in ARMS:
        assert dut.GetOutputPort(f"{name}_marker_valid").Eval(context)[0] == 0
        np.testing.assert_array_equal(
            dut.GetOutputPort(f"{name}_marker").Eval(context), held[name]
        )
        np.testing.assert_array_equal(
            context.get_discrete_state(
                dut.bounds_state_index(name)
            ).get_value(),
            roi.EMPTY_BOUNDS,
        )
