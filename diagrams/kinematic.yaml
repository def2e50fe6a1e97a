# Kinematic closed loop of P1 (no contact): push_servo.pushing.kinematic.
# Loaded with pydrake.common.yaml.yaml_load_typed into KinematicConfig;
# every key is optional (the dataclass defaults fill the rest).
#
# Gains: P1 eq. (24)-(25). These satisfy P1 eq. (26) and (46) with margin
# for T = I, and make the alpha-phi modes (eq. 48, real part -N/2 = -0.3)
# faster than the rho mode (-k_rho = -0.2), so that |omega| <= v/r does
# not bind at the end of the motion (see tests/pushing/
# test_pushing_kinematic.py for the reachable starts).
gains:
  k_rho: 0.2
  k_alpha: 1.4
  k_phi: 0.6
k_e: 2.0                       # P1 eq. (65) tracking gain (1/s)

# Ground-truth camera (the controller never sees it). Drake camera frame:
# z along the optical axis, x right, y down. look_at_m gives the optical
# axis; leave it empty ([]) to use rpy_deg (nadir is [180, 0, 0]).
camera:
  position_m: [0.55, -0.75, 1.25]
  look_at_m: [0.55, 0.05, 0.0]
  roll_deg: 0.0
  rpy_deg: [180.0, 0.0, 0.0]
  focal_mm: 3.3                # f_px = focal_mm / pixel_size_mm = 550 px
  pixel_size_mm: 0.006
  focal_px: 0.0                # > 0 overrides focal_mm / pixel_size_mm
  width: 640
  height: 480

box_size_m: [0.40, 0.30]          # true top face (x, y)
nominal_box_size_m: [0.40, 0.30]  # what the controller assumes
start_pose: [0.40, 0.30, 35.0]    # [x m, y m, yaw deg]
goal_pose: [0.60, 0.0, 0.0]

mu: 0.5                        # fingertip-box friction (P1 eq. 59)
restrict_to_box_faces: true    # false: push in any direction (no eq. 59)
delta_gamma_deg: 10.0          # P1 eq. (60)-(61) margin
direction: optimal             # optimal | random | fixed
fixed_direction_deg: 90.0      # object-frame angle of y when "fixed"
direction_samples: 720
omega_saturation: true         # P1 eq. (43)-(44)
world_speed_model: pushers     # pushers | image_scale | fixed
speed_scale_m_per_px: 0.001    # used by "fixed" (P1 eq. 27, 1 mm per px)

dt: 0.04                       # control period (s), a 25 Hz camera
duration: 90.0
stop_rho_px: 0.005             # stop when rho_bar and |phi_bar| are below
stop_phi_deg: 0.01
pixel_noise_px: 0.0            # std of the corner noise (px)
pusher_offset_px: 0.0          # initial tool offset along the object x axis
seed: 0
