"""Checks of every scenario field at load, each failure one line naming it.

``check_fields(scenario=...)`` raises ``ConfigError`` with a message
``"<dotted key>: <what is wrong> (got <value>)"``. It checks

- every number in the scenario (ours and Drake's config types) is finite;
- list lengths (3-vectors, the arms' 7 joints, the occluder's 2 sizes);
- sizes, masses, frictions, durations, periods and rates are positive;
- the cameras' intrinsics (Drake's own ``CameraConfig`` checks are run and
  their message rephrased);
- head moves and zooms are in time order and inside the run;
- P1's gain conditions, with ``T = 1`` (the nominal image-to-world maps):
  the gains are positive (eq. 24-25), ``k_alpha > k_phi + k_rho`` (local
  stability, eq. 29, i.e. eq. 26 at ``T^min = T^max = 1``) and
  ``2 (k_rho + k_phi) > k_alpha`` (forward motion near the goal, eq. 46,
  which with eq. 45 keeps ``|omega| <= v / r``, eq. 43; eq. 42 itself
  bounds the state, not the gains, and is kept by the planner's choice of
  the motion direction);
- an occluder window has ``stop >= start``;
- the projected features' pixel noise is ``>= 0``.

A check that names a field the schema does not have is a programming
error (AttributeError), not a user's.
"""

import math
import numbers

from push_servo.config_io import ConfigError


def _get(root, key: str):
    value = root
    for name in key.split("."):
        value = getattr(value, name)
    return value


def _fields(obj):
    """(name, value) of a dataclass or a Drake config object, else None."""
    names = getattr(obj, "__dataclass_fields__", None)
    if names is None:
        names = [f.name for f in getattr(type(obj), "__fields__", ())]
    if not names:
        return None
    return [(name, getattr(obj, name)) for name in names]


def check_finite(*, value, key: str) -> None:
    """Every real number under ``value`` is finite (NaN, inf rejected)."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return
    if isinstance(value, numbers.Real):
        if not math.isfinite(value):
            raise ConfigError(f"{key}: must be a finite number (got {value})")
        return
    if isinstance(value, list | tuple):
        for i, item in enumerate(value):
            check_finite(value=item, key=f"{key}[{i}]")
        return
    fields = _fields(value)
    for name, item in fields or ():
        check_finite(value=item, key=f"{key}.{name}" if key else name)


class _Checker:
    def __init__(self, root, *, prefix: str = ""):
        self.root = root
        self.prefix = prefix

    def key(self, key: str) -> str:
        return f"{self.prefix}{key}"

    def value(self, key: str):
        return _get(self.root, key)

    def fail(self, key: str, what: str, value) -> None:
        raise ConfigError(f"{self.key(key)}: {what} (got {value!r})")

    def length(self, key: str, n: int) -> None:
        value = self.value(key)
        if len(value) != n:
            self.fail(key, f"must have {n} values, not {len(value)}", value)

    def positive(self, *keys: str) -> None:
        for key in keys:
            value = self.value(key)
            values = value if isinstance(value, list) else [value]
            if not all(v > 0 for v in values):
                self.fail(key, "must be > 0", value)

    def nonnegative(self, *keys: str) -> None:
        for key in keys:
            value = self.value(key)
            if not value >= 0:
                self.fail(key, "must be >= 0", value)

    def between(self, key: str, low: float, high: float) -> None:
        value = self.value(key)
        if not low <= value <= high:
            self.fail(key, f"must be in [{low}, {high}]", value)


def check_fields(*, scenario, run_key: str = "duration") -> None:
    """Raises ConfigError (one line naming the key) for a bad field.

    ``run_key`` names the field that bounds the run (``"duration"`` for
    ``push-servo scene`` and ``track``, ``"park.max_time"`` for ``park``
    and ``campaign``): head moves and zooms must fall inside it.
    """
    check_finite(value=scenario, key="")
    c = _Checker(scenario)
    c.positive("duration")
    c.nonnegative("seed")
    _check_plant(c)
    _check_simulator(c)
    _check_arms(c, scenario)
    c.length("box.size", 3)
    c.positive("box.size", "box.mass", "box.mu_table", "box.mu_fingertip")
    c.length("box.start", 3)
    c.length("box.goal", 3)
    _check_head(c, scenario, run_key=run_key)
    c.positive("recording.publish_period")
    c.nonnegative(
        "controller.rig_error",
        "controller.inertia_error",
        "controller.rotation_prior_error_deg",
        "controller.max_blind_time",
    )
    for key in ("controller.rig_error", "controller.inertia_error"):
        value = c.value(key)
        if not value < 1.0:
            c.fail(key, "must be < 1 (a relative error)", value)
    c.positive("controller.torque_period")
    window = c.value("controller.rotation_window")
    if window < 2:
        c.fail("controller.rotation_window", "must be >= 2", window)
    c.length("track.centre", 3)
    c.positive("track.radius")
    _check_park(c)
    c.nonnegative("perception.pixel_noise_px")
    _check_occluder(scenario)
    _check_campaign(c)


def _check_plant(c: _Checker) -> None:
    c.nonnegative("plant_config.time_step")
    c.positive("plant_config.penetration_allowance")
    c.positive("plant_config.stiction_tolerance")
    choices = {
        "plant_config.contact_model": (
            "point",
            "hydroelastic",
            "hydroelastic_with_fallback",
        ),
        "plant_config.discrete_contact_approximation": (
            "",
            "tamsi",
            "sap",
            "similar",
            "lagged",
        ),
    }
    for key, allowed in choices.items():
        value = c.value(key)
        if value not in allowed:
            c.fail(
                key, f"must be one of {', '.join(map(repr, allowed))}", value
            )


def _check_simulator(c: _Checker) -> None:
    from pydrake.systems.analysis import GetIntegrationSchemes

    c.nonnegative("simulator_config.target_realtime_rate")
    c.positive("simulator_config.max_step_size", "simulator_config.accuracy")
    scheme = c.value("simulator_config.integration_scheme")
    schemes = GetIntegrationSchemes()
    if scheme not in schemes:
        c.fail(
            "simulator_config.integration_scheme",
            f"must be one of {', '.join(schemes)}",
            scheme,
        )


def _check_arms(c: _Checker, scenario) -> None:
    arms = c.value("arms")
    if not 1 <= len(arms) <= 2:
        c.fail("arms", f"must list 1 or 2 arms, not {len(arms)}", len(arms))
    names = [arm.name for arm in arms]
    for i, arm in enumerate(arms):
        a = _Checker(arm, prefix=f"arms[{i}].")
        if not arm.name or names.count(arm.name) > 1:
            a.fail("name", "must be a non-empty name of its own", arm.name)
        a.length("base_xy_yaw", 3)
        a.length("q0", 7)
        if not arm.tool:
            a.fail("tool", "must name an SDF model", arm.tool)


def _check_times(c: _Checker, key: str, steps, *, end: float, run_key: str):
    last = -math.inf
    for i, step in enumerate(steps):
        k = f"{key}[{i}].time"
        if step.time < 0.0:
            c.fail(k, "must be >= 0", step.time)
        if step.time < last:
            end_of = "the end of " if hasattr(step, "duration") else ""
            c.fail(
                k,
                f"must not be before {end_of}{key}[{i - 1}] ({last} s): list "
                "them in time order",
                step.time,
            )
        if step.time > end:
            c.fail(
                k,
                f"is after the end of the run ({run_key} = {end} s)",
                step.time,
            )
        last = step.time + getattr(step, "duration", 0.0)


def _check_head(c: _Checker, scenario, *, run_key: str) -> None:
    head = scenario.stereo_head
    c.length("stereo_head.position", 3)
    c.length("stereo_head.look_at", 3)
    if list(head.position) == list(head.look_at):
        c.fail("stereo_head.look_at", "must differ from position", head.look_at)
    c.positive(
        "stereo_head.baseline",
        "stereo_head.focal_px",
        "stereo_head.camera.width",
        "stereo_head.camera.height",
        "stereo_head.camera.fps",
        "stereo_head.camera.clipping_near",
        "stereo_head.camera.clipping_far",
    )
    camera = head.camera
    if camera.clipping_far <= camera.clipping_near:
        c.fail(
            "stereo_head.camera.clipping_far",
            f"must be > clipping_near ({camera.clipping_near})",
            camera.clipping_far,
        )
    for axis, size in (("x", camera.width), ("y", camera.height)):
        centre = getattr(camera, f"center_{axis}")
        if centre is not None and not 0.0 < centre < size:
            c.fail(
                f"stereo_head.camera.center_{axis}",
                f"must be inside the image (0, {size})",
                centre,
            )
    _check_drake_camera(head)
    end = c.value(run_key)
    for i, move in enumerate(head.moves):
        m = _Checker(move, prefix=f"stereo_head.moves[{i}].")
        m.length("rotation_deg", 3)
        m.length("translation", 3)
    _check_times(c, "stereo_head.moves", head.moves, end=end, run_key=run_key)
    for i, zoom in enumerate(head.zooms):
        z = _Checker(zoom, prefix=f"stereo_head.zooms[{i}].")
        z.positive("focal_scale")
        z.nonnegative("duration")
    _check_times(c, "stereo_head.zooms", head.zooms, end=end, run_key=run_key)


def _check_drake_camera(head) -> None:
    """Runs Drake's checks of both cameras; rephrases their message."""
    from push_servo.scene.stereo_head import camera_configs

    for camera in camera_configs(config=head):
        try:
            camera.MakeCameras()
        except (RuntimeError, ValueError) as e:
            text = " ".join(str(e).split())
            raise ConfigError(
                f"stereo_head.camera: Drake rejects the {camera.name} "
                f"camera's configuration: {text}"
            ) from None


def _check_park(c: _Checker) -> None:
    gains = ("park.k_rho", "park.k_alpha", "park.k_phi")
    c.positive(*gains)
    k_rho, k_alpha, k_phi = (c.value(k) for k in gains)
    if not k_alpha > k_phi + k_rho:
        c.fail(
            "park.k_alpha",
            "breaks P1 eq. (29) (local stability, eq. 26 with T = 1): "
            f"k_alpha must be > k_phi + k_rho = {k_phi + k_rho:g}",
            k_alpha,
        )
    if not 2.0 * (k_rho + k_phi) > k_alpha:
        c.fail(
            "park.k_alpha",
            "breaks P1 eq. (46) (forward motion, |omega| <= v/r near "
            "the goal, with T = 1): k_alpha must be < 2 (k_rho + k_phi) "
            f"= {2.0 * (k_rho + k_phi):g}",
            k_alpha,
        )

    c.positive(
        "park.mu",
        "park.max_push_speed_px",
        "park.clearance",
        "park.approach_speed",
        "park.fingertip_radius",
        "park.rho_tol_px",
        "park.phi_tol_deg",
        "park.stall_time",
        "park.wait_timeout",
        "park.max_time",
        "park.turn_tol_deg",
        "park.turn_rate_deg_s",
        "park.stall_rho_px",
        "park.stall_phi_deg",
        "park.min_segment_time",
        "park.approach_tolerance",
        "park.approach_timeout",
        "park.features_lost_timeout",
    )
    c.nonnegative(
        "park.terminal_rho_px",
        "park.k_e",
        "park.tracking_deadband",
        "park.standoff",
        "park.preload",
        "park.max_lead",
        "park.max_side_lead",
        "park.k_turn",
        "park.max_turn_lag_deg",
        "park.k_slip",
        "park.settle_time",
        "park.retreat",
        "park.arm_max_cross",
        "park.turn_above_deg",
        "park.turn_lead_deg",
        "park.turn_press",
        "park.turn_corner_margin",
        "park.segment_settle_time",
    )
    c.between("park.delta_gamma_deg", 0.0, 89.0)
    c.between("park.arm_side_cone_deg", 0.0, 180.0)
    c.between("park.turn_efficiency", 0.05, 1.0)


def _check_occluder(scenario) -> None:
    occluder = scenario.occluder
    o = _Checker(occluder, prefix="occluder.")
    o.nonnegative("start")
    if occluder.stop < occluder.start:
        o.fail("stop", f"must be >= start ({occluder.start} s)", occluder.stop)
    o.length("size", 2)
    o.positive("size", "distance")


def _check_campaign(c: _Checker) -> None:
    from push_servo.park.campaign import DISTRIBUTIONS

    kind = c.value("campaign.kind")
    if kind not in DISTRIBUTIONS:
        names = ", ".join(DISTRIBUTIONS)
        c.fail("campaign.kind", f"must be one of {names}", kind)
    for key, strict in (("campaign.offset_m", 0), ("campaign.focal_scale", 1)):
        c.length(key, 2)
        a, b = c.value(key)
        if not (a > 0.0 if strict else a >= 0.0) or not a <= b:
            bound = "0 < low" if strict else "0 <= low"
            c.fail(key, f"must be a range [low, high], {bound} <= high", [a, b])
    c.between("campaign.bearing_deg", 0.0, 90.0)
    c.between("campaign.yaw_deg", 0.0, 180.0)
    c.nonnegative("campaign.head_shift_m")
    c.between("campaign.head_turn_deg", 0.0, 45.0)
