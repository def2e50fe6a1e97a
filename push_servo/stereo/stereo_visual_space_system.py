"""The StereoVisualSpace LeafSystem: P2 sec. II as one Drake block."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from push_servo.stereo.monocular_fix import nearest_on_ray, predicted_point
from push_servo.stereo.rig import project_points
from push_servo.stereo.rotation_estimator import (
    RotationEstimate,
    RotationEstimatorParams,
    estimate_R_ClW,
    spans_two_poses,
)
from push_servo.stereo.triangulation import (
    is_triangulation_valid,
    triangulate_points,
)
from push_servo.stereo.visual_space import (
    calc_J_img,
    to_visual_frame,
    virtual_depths,
    visual_position,
)

_DEFAULT_ESTIMATOR = RotationEstimatorParams()


class StereoVisualSpace(LeafSystem):
    """Triangulation, visual position, image Jacobian and online R_ClW.

    .. pydrake_system::

        name: StereoVisualSpace
        input_ports:
        - left_pixel
        - right_pixel
        - left_pixel_valid
        - right_pixel_valid
        - p_WT
        output_ports:
        - X_s
        - p_ClT
        - R_ClW
        - J_img
        - valid
        - seen
        - left_pixel_estimate

    Implements P2 sec. II with the controller's *nominal* stereo rig:

    - ``p_ClT`` (3, m): the tool point T triangulated from ``left_pixel``
      and ``right_pixel`` (2 each, px), P2 eq. (1).
    - ``X_s`` (3, px): its position in the 3-D visual space, eq. (2)-(8).
    - ``R_ClW`` (9, row-major): the current estimate of the orientation of
      the world (robot base) frame in the left camera frame, eq. (15).
    - ``J_img`` (9, row-major, px/m): eq. (12) at the current point,
      Xdot_s = J_img v_WT, with the window's map ``A_ClW`` in place of
      R_ClW (``rotation_estimator.servo_map``: R_ClW stretched along the
      depth where the nominal reconstruction is); the monocular fix's
      dead reckoning takes the same map.
    - ``valid`` (1): 1.0 when the point is known (below) and is finite,
      in front of both real cameras and in front of both virtual
      cameras; else 0.0. When it is 0.0, ``X_s``, ``p_ClT`` and ``J_img``
      are zeros and must not be used.
    - ``seen`` (1): 1.0 when either image sees the marker now (``valid``
      without ``seen``: the blind fix below).
    - ``left_pixel_estimate`` (2, px): ``left_pixel`` when the left image
      sees the marker, else the point's projection into the nominal left
      camera.

    The point is the triangulation when both ``left_pixel_valid`` and
    ``right_pixel_valid`` are > 0.5 (a stereo fix). While only one image
    sees the marker, while the arm has moved less than
    ``max_monocular_travel`` since the last stereo fix, it is the
    monocular fix of ``monocular_fix`` (the point of
    that image's viewing ray nearest the one predicted from the arm's own
    motion, ``p_WT``, and the current R_ClW: P2's J_s qdot prediction
    carries the depth, the image the rest), made at each camera sample and
    held until the next: a marker hidden in one image by the other arm or
    the box does not stop the arm. While neither image sees it, for at
    most ``max_blind_time`` since either image last saw it (a stereo or a
    monocular fix, within the same travel), the point is the prediction
    alone (the blind fix: P2's J_s qdot prediction, a short loss
    predicted through). Only stereo fixes enter the rotation estimate.

    Timing (design choice): ``X_s``, ``p_ClT``, ``J_img`` and ``valid`` are
    pure output computations (direct feedthrough from the three pixel
    inputs; sampling and hold belong to the camera upstream), so that they
    never lag the pixels they come from; the triangulation behind them is
    done once per change of the pixels (a cache entry, ``measurement``).
    ``p_WT`` has no direct feedthrough.
    The rotation estimate is discrete state, updated by a periodic discrete
    update every ``period`` seconds (the camera rate, e.g. 1/25 s): at each
    sample a valid pair (p_WT, p_ClT) enters a sliding window of
    ``window_length`` pairs (a ring buffer in the discrete state, so the
    context holds all of it) and R_ClW and A_ClW are refitted unless the
    window is degenerate (``rotation_estimator.estimate_R_ClW``), in which
    case the previous estimate is kept. The same update is also declared
    as a forced discrete update, so ``CalcForcedDiscreteVariableUpdate``
    runs one sample.

    Args:
        rig: the nominal StereoRig (never the true one).
        cameras: the VirtualCameras (user-defined).
        period: camera sample period [s] of the rotation update.
        offset: time of the first sample [s].
        window_length, min_spread, min_pairs, min_separation: as in
            ``SlidingWindowRotationEstimator``.
        max_residual: a fit whose residual RMS [m] (of ``A_ClW``, which a
            consistent window from a far head needs) exceeds this means
            the window holds pairs from two head poses (the head has
            moved): the fit is discarded, the previous estimate kept, and
            the window emptied but for its newest ``keep_on_reset`` pairs,
            so that the new pose is estimated from consistent pairs only.
        max_relative_residual: the same for a fit whose residual exceeds
            this fraction of the RMS of the window's ways
            (``rotation_estimator.spans_two_poses``).
        initial_R_ClW: estimate used before the first fit (identity if
            None).
        estimate_rotation: fit R_ClW at the samples (else it stays
            ``initial_R_ClW``; the monocular fix still runs).
        max_monocular_travel: how far [m] the arm's point ``p_WT`` may
            have moved since the last stereo fix while one image alone
            still gives the point. Its depth is dead reckoned from the
            arm's motion, so it drifts by the nominal models' error
            (R_ClW's and the rig's scale, a few per cent) times that
            motion, not with time: a marker hidden in one image through a
            slow push is followed to its end (wide seed 1019, its own
            wrist hiding it in the right image for 10 s).
        max_blind_time: how long after either image last saw the marker
            [s] the prediction alone gives the point while neither image
            sees it (0: not at all; it drifts in all three directions).
            Counted from the last stereo fix only, a marker followed in
            one image for longer than this was lost at once when the
            other image lost it too, and the arms held with nothing left
            to back off from (wide seed 1016).
    """

    def __init__(
        self,
        *,
        rig,
        cameras,
        period=1.0 / 25.0,
        offset=0.0,
        window_length=50,
        min_spread=_DEFAULT_ESTIMATOR.min_spread,
        min_pairs=_DEFAULT_ESTIMATOR.min_pairs,
        min_separation=_DEFAULT_ESTIMATOR.min_separation,
        initial_R_ClW=None,
        max_residual=_DEFAULT_ESTIMATOR.max_residual,
        max_relative_residual=_DEFAULT_ESTIMATOR.max_relative_residual,
        keep_on_reset=_DEFAULT_ESTIMATOR.keep_on_reset,
        estimate_rotation=True,
        max_monocular_travel=0.15,
        max_blind_time=0.0,
    ):
        super().__init__()
        if window_length < 3:
            raise ValueError("window_length must be at least 3")
        self._rig = rig
        self._cameras = cameras
        self._window_length = int(window_length)
        self._min_spread = float(min_spread)
        self._min_pairs = int(min_pairs)
        self._min_separation = float(min_separation)
        self._max_residual = float(max_residual)
        self._max_relative_residual = float(max_relative_residual)
        self._keep_on_reset = int(keep_on_reset)
        self._max_monocular_travel = float(max_monocular_travel)
        self._max_blind_time = float(max_blind_time)
        self._estimate_rotation = bool(estimate_rotation)

        self._left = self.DeclareVectorInputPort("left_pixel", 2)
        self._right = self.DeclareVectorInputPort("right_pixel", 2)
        self._left_valid = self.DeclareVectorInputPort("left_pixel_valid", 1)
        self._right_valid = self.DeclareVectorInputPort("right_pixel_valid", 1)
        self._p_WT = self.DeclareVectorInputPort("p_WT", 3)

        R0 = np.eye(3) if initial_R_ClW is None else np.asarray(initial_R_ClW)
        self._R_index = self.DeclareDiscreteState(
            BasicVector(np.asarray(R0, dtype=float).reshape(9))
        )
        # The servo's map A_ClW (rotation_estimator.servo_map).
        self._A_index = self.DeclareDiscreteState(
            BasicVector(np.asarray(R0, dtype=float).reshape(9))
        )
        # Residual RMS of the last fit [m]; -1 means "no fit yet".
        self._residual_index = self.DeclareDiscreteState(BasicVector([-1.0]))
        # Ring buffer of pairs: row k = [p_WT (3), p_ClT (3)].
        self._window_index = self.DeclareDiscreteState(6 * self._window_length)
        # [number of stored pairs, next slot to write].
        self._count_index = self.DeclareDiscreteState(2)
        # The reference of the monocular prediction: [p_WT (3), p_ClT (3),
        # time either image last saw the marker, 1 once there is a stereo
        # fix, p_WT at the last stereo fix (3)].
        self._fix_index = self.DeclareDiscreteState(11)
        # The monocular fix: [p_ClT (3), 1 when it holds].
        self._mono_index = self.DeclareDiscreteState(4)

        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=offset, update=self._update
        )
        self.DeclareForcedDiscreteUpdateEvent(self._update)

        pixels = {
            self.input_port_ticket(port.get_index())
            for port in (
                self._left,
                self._right,
                self._left_valid,
                self._right_valid,
            )
        } | {self.xd_ticket()}
        # (valid, p_ClT), computed once per change of the pixels or the
        # state for the outputs (each computed it anew before).
        self._measurement = self.DeclareCacheEntry(
            description="measurement",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make((False, np.zeros(3))),
                calc=lambda c, v: v.set_value(self._calc_measurement(c)),
            ),
            prerequisites_of_calc=pixels,
        )
        pixels = {self._measurement.ticket()}
        self.DeclareVectorOutputPort(
            "X_s", 3, self._calc_X_s, prerequisites_of_calc=pixels
        )
        self.DeclareVectorOutputPort(
            "p_ClT", 3, self._calc_p_ClT, prerequisites_of_calc=pixels
        )
        self.DeclareVectorOutputPort(
            "R_ClW",
            9,
            self._calc_R_ClW,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.DeclareVectorOutputPort(
            "J_img",
            9,
            self._calc_J_img,
            prerequisites_of_calc=pixels | {self.xd_ticket()},
        )
        self.DeclareVectorOutputPort(
            "valid", 1, self._calc_valid, prerequisites_of_calc=pixels
        )
        self.DeclareVectorOutputPort(
            "seen",
            1,
            self._calc_seen,
            prerequisites_of_calc={
                self.input_port_ticket(self._left_valid.get_index()),
                self.input_port_ticket(self._right_valid.get_index()),
            },
        )
        self.DeclareVectorOutputPort(
            "left_pixel_estimate",
            2,
            self._calc_left_pixel_estimate,
            prerequisites_of_calc=pixels,
        )

    # ----- the measurement -------------------------------------------------

    def _seen(self, context):
        """(left, right): whether each image sees the marker."""
        return (
            self._left_valid.Eval(context)[0] > 0.5,
            self._right_valid.Eval(context)[0] > 0.5,
        )

    def _stereo(self, context):
        """Returns (valid, p_ClT) of the stereo fix of the pixel inputs."""
        if not all(self._seen(context)):
            return False, np.zeros(3)
        uv_l = self._left.Eval(context)
        uv_r = self._right.Eval(context)
        p_ClT = triangulate_points(rig=self._rig, uv_l=uv_l, uv_r=uv_r)
        return self._checked(p_ClT)

    def _measure(self, context):
        """Returns (valid, p_ClT) (the cache entry; p_ClT must not be
        modified)."""
        return self._measurement.Eval(context)

    def _calc_measurement(self, context):
        """(valid, p_ClT): the stereo fix, else the monocular one held in
        the state."""
        if all(self._seen(context)):
            return self._stereo(context)
        mono = context.get_discrete_state(self._mono_index).get_value()
        if mono[3] > 0.5:
            return self._checked(np.array(mono[:3]))
        return False, np.zeros(3)

    def _checked(self, p_ClT):
        """(valid, p_ClT) of a point: in front of the real and the
        virtual cameras."""
        if not is_triangulation_valid(rig=self._rig, p_ClQ=p_ClT):
            return False, np.zeros(3)
        d_1, d_2 = virtual_depths(
            cameras=self._cameras,
            p_VQ=to_visual_frame(cameras=self._cameras, p_ClQ=p_ClT),
        )
        if not (d_1 > 0.0 and d_2 > 0.0):
            return False, np.zeros(3)
        return True, p_ClT

    def _R_ClW(self, context):
        value = context.get_discrete_state(self._R_index).get_value()
        return np.asarray(value).reshape(3, 3)

    def _A_ClW(self, context):
        value = context.get_discrete_state(self._A_index).get_value()
        return np.asarray(value).reshape(3, 3)

    def _calc_X_s(self, context, output):
        valid, p_ClT = self._measure(context)
        X_s = np.zeros(3)
        if valid:
            p_VT = to_visual_frame(cameras=self._cameras, p_ClQ=p_ClT)
            X_s = visual_position(cameras=self._cameras, p_VQ=p_VT)
        output.SetFromVector(X_s)

    def _calc_p_ClT(self, context, output):
        _, p_ClT = self._measure(context)
        output.SetFromVector(p_ClT)

    def _calc_R_ClW(self, context, output):
        output.SetFromVector(self._R_ClW(context).reshape(9))

    def _calc_J_img(self, context, output):
        valid, p_ClT = self._measure(context)
        J_img = np.zeros((3, 3))
        if valid:
            p_VT = to_visual_frame(cameras=self._cameras, p_ClQ=p_ClT)
            J_img = calc_J_img(
                cameras=self._cameras, p_VQ=p_VT, R_ClW=self._A_ClW(context)
            )
        output.SetFromVector(J_img.reshape(9))

    def _calc_valid(self, context, output):
        valid, _ = self._measure(context)
        output.SetFromVector([1.0 if valid else 0.0])

    def _calc_seen(self, context, output):
        output.SetFromVector([1.0 if any(self._seen(context)) else 0.0])

    def _calc_left_pixel_estimate(self, context, output):
        uv_l = np.array(self._left.Eval(context), dtype=float)
        left_seen, _ = self._seen(context)
        if not left_seen:
            valid, p_ClT = self._measure(context)
            if valid:
                uv_l, _ = project_points(rig=self._rig, p_ClQ=p_ClT)
        output.SetFromVector(uv_l)

    # ----- the monocular fix -----------------------------------------------

    def _update_monocular(self, context, discrete_state, *, stereo, p_WT):
        """The reference and the monocular fix of this sample (``stereo``:
        the stereo fix, (valid, p_ClT))."""
        fix = np.array(context.get_discrete_state(self._fix_index).get_value())
        mono = np.zeros(4)
        t = context.get_time()
        left_seen, right_seen = self._seen(context)
        finite = bool(np.all(np.isfinite(p_WT)))
        if stereo[0] and finite:
            fix = np.concatenate([p_WT, stereo[1], [t, 1.0], p_WT])
        elif finite and fix[7] > 0.5 and not (left_seen and right_seen):
            # One image: the monocular fix; neither: the blind fix.
            one = left_seen != right_seen
            near = (
                np.linalg.norm(p_WT - fix[8:11]) <= self._max_monocular_travel
            )
            blind = self._max_blind_time > 0.0 and (
                t - fix[6] <= self._max_blind_time
            )
            if near and (one or blind):
                p_ClT = predicted_point(
                    p_ClT0=fix[3:6],
                    p_WT0=fix[:3],
                    p_WT=p_WT,
                    R_ClW=self._A_ClW(context),
                )
                if one:
                    side = "left" if left_seen else "right"
                    uv = (self._left if left_seen else self._right).Eval(
                        context
                    )
                    p_ClT = nearest_on_ray(
                        rig=self._rig, side=side, uv=uv, p_ClQ=p_ClT
                    )
                    fix[:7] = np.concatenate([p_WT, p_ClT, [t]])  # the next's
                mono = np.concatenate([p_ClT, [1.0]])
        discrete_state.get_mutable_vector(self._fix_index).SetFromVector(fix)
        discrete_state.get_mutable_vector(self._mono_index).SetFromVector(mono)

    # ----- the rotation estimate (P2 eq. 15) -------------------------------

    def _update(self, context, discrete_state):
        window = np.array(
            context.get_discrete_state(self._window_index).get_value()
        ).reshape(self._window_length, 6)
        count, slot = (
            int(round(v))
            for v in context.get_discrete_state(self._count_index).get_value()
        )
        valid, p_ClT = self._stereo(context)
        p_WT = np.asarray(self._p_WT.Eval(context), dtype=float)
        self._update_monocular(
            context, discrete_state, stereo=(valid, p_ClT), p_WT=p_WT
        )
        if not self._estimate_rotation:
            return
        if valid and np.all(np.isfinite(p_WT)):
            last = window[(slot - 1) % self._window_length, :3]
            far_enough = (
                count == 0
                or self._min_separation <= 0.0
                or np.linalg.norm(p_WT - last) >= self._min_separation
            )
            if far_enough:
                window[slot] = np.concatenate([p_WT, p_ClT])
                slot = (slot + 1) % self._window_length
                count = min(count + 1, self._window_length)
                self._store_window(discrete_state, window, count, slot)
        stored = window[:count]
        estimate = estimate_R_ClW(
            p_WQ=stored[:, :3],
            p_ClQ=stored[:, 3:],
            min_spread=self._min_spread,
            min_pairs=self._min_pairs,
        )
        if estimate is not None and spans_two_poses(
            estimate=estimate,
            p_ClQ=stored[:, 3:],
            max_residual=self._max_residual,
            max_relative_residual=self._max_relative_residual,
        ):
            # Pairs from two head poses: start the window again.
            keep = min(count, self._keep_on_reset)
            rows = (slot - keep + np.arange(keep)) % self._window_length
            newest = window[rows]
            window[:] = 0.0
            window[:keep] = newest
            self._store_window(
                discrete_state, window, keep, keep % self._window_length
            )
        elif estimate is not None:
            discrete_state.get_mutable_vector(self._R_index).SetFromVector(
                estimate.R_ClW.reshape(9)
            )
            discrete_state.get_mutable_vector(self._A_index).SetFromVector(
                estimate.A_ClW.reshape(9)
            )
            discrete_state.get_mutable_vector(
                self._residual_index
            ).SetFromVector([estimate.residual_rms])

    def _store_window(self, discrete_state, window, count, slot):
        discrete_state.get_mutable_vector(self._window_index).SetFromVector(
            window.reshape(-1)
        )
        discrete_state.get_mutable_vector(self._count_index).SetFromVector(
            [count, slot]
        )

    # ----- accessors -------------------------------------------------------

    def get_rotation_estimate(self, context):
        """The RotationEstimate held in ``context`` (residual inf: no fit)."""
        residual = context.get_discrete_state(self._residual_index)[0]
        return RotationEstimate(
            R_ClW=self._R_ClW(context).copy(),
            residual_rms=float("inf") if residual < 0.0 else float(residual),
            A_ClW=self._A_ClW(context).copy(),
        )

    def get_num_pairs(self, context):
        """Number of (p_WT, p_ClT) pairs in the window held in ``context``."""
        return int(round(context.get_discrete_state(self._count_index)[0]))

    def set_initial_rotation(self, context, R_ClW):
        """Sets the rotation estimate in ``context`` (e.g. a rough guess),
        and the servo's map to it."""
        for index in (self._R_index, self._A_index):
            context.get_mutable_discrete_state(index).SetFromVector(
                np.asarray(R_ClW, dtype=float).reshape(9)
            )
