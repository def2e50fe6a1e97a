plant_config:
  time_step: 0.001
  use_sampled_output_ports: true
  penetration_allowance: 0.001
  stiction_tolerance: 0.0001
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: sap
  sap_near_rigid_threshold: 1.0
  contact_surface_representation: polygon
  adjacent_bodies_collision_filters: true
simulator_config:
  integration_scheme: runge_kutta3
  max_step_size: 0.1
  accuracy: 0.0001
  use_error_control: true
  start_time: 0.0
  target_realtime_rate: 0.0
  publish_every_time_step: false
arms:
- name: iiwa_left
  base_xy_yaw: [-0.15, 0.35, 0.0]
  q0: [-0.0445, 0.4449, -0.0076, -1.4133, -0.0003, 1.2663, 0.0]
  tool: package://push_servo/tools/pusher_tool_left.sdf
- name: iiwa_right
  base_xy_yaw: [-0.15, -0.35, 0.0]
  q0: [0.0445, 0.4449, 0.0076, -1.4133, 0.0003, 1.2663, 0.0]
  tool: package://push_servo/tools/pusher_tool_right.sdf
box:
  size: [0.4, 0.3, 0.15]
  mass: 2.0
  start: [0.52, 0.02, 93.0]
  goal: [0.74, 0.0, 90.0]
  mu_table: 0.3
  mu_fingertip: 0.5
  enabled: true
stereo_head:
  position: [1.3, 0.0, 1.35]
  look_at: [0.5, 0.0, 0.0]
  roll_deg: 0.0
  baseline: 0.15
  focal_px: 560.0
  camera:
    width: 640
    height: 480
    focal: !FovDegrees
      y: 45.0
    clipping_near: 0.05
    clipping_far: 10.0
    z_near: 0.1
    z_far: 5.0
    X_PB:
      translation: [0.0, 0.0, 0.0]
      rotation: {}
    X_BC:
      translation: [0.0, 0.0, 0.0]
      rotation: {}
    X_BD:
      translation: [0.0, 0.0, 0.0]
      rotation: {}
    renderer_name: vtk
    renderer_class: RenderEngineVtk
    background:
      rgba: [0.8, 0.8980392156862745, 1.0, 1.0]
    name: preview_camera
    fps: 25.0
    capture_offset: 0.0
    output_delay: 0.0
    rgb: true
    depth: false
    label: false
    show_rgb: false
    do_compress: true
    lcm_bus: default
  moves: []
  zooms: []
cameras_enabled: true
fiducials: false
occluder:
  start: 0.0
  stop: 0.0
  size: [0.5, 0.4]
  distance: 0.25
recording:
  enabled: true
  publish_period: 0.04
  show_proximity: false
controller:
  rig_error: 0.05
  inertia_error: 0.2
  rotation_prior_error_deg: 10.0
  estimate_rotation: true
  rotation_window: 40
  torque_period: 0.002
track:
  centre: [0.5, 0.0, 0.4]
  radius: 0.2
  omega: 1.0
  synthetic_features: false
park:
  k_rho: 0.25
  k_alpha: 1.4
  k_phi: 0.6
  terminal_rho_px: 10.0
  k_e: 0.0
  tracking_deadband: 0.005
  mu: 0.1
  delta_gamma_deg: 10.0
  max_push_speed_px: 40.0
  standoff: 0.06
  clearance: 0.1
  approach_speed: 0.15
  preload: 0.003
  max_lead: 0.01
  max_side_lead: 0.03
  k_turn: 1.0
  max_turn_lag_deg: 6.0
  k_slip: 1.0
  omega_lever: lateral
  reference: centre
  fingertip_radius: 0.02
  rho_tol_px: 2.0
  phi_tol_deg: 1.0
  settle_time: 0.5
  stall_time: 8.0
  stall_rho_px: 0.5
  stall_phi_deg: 0.2
  wait_timeout: 5.0
  max_time: 60.0
  retreat: 0.06
  arm_side_cone_deg: 75.0
  arm_max_cross: 0.1
  turn_first: true
  turn_to: facing_goal
  turn_tol_deg: 3.0
  turn_above_deg: 20.0
  turn_lead_deg: 4.0
  turn_press: 0.002
  turn_rate_deg_s: 8.0
  turn_corner_margin: 0.04
  min_segment_time: 0.5
  segment_settle_time: 0.3
  approach_tolerance: 1000000000.0
  approach_timeout: 2.0
  features_lost_timeout: 1000000000.0
campaign:
  kind: default
  offset_m: [0.1, 0.3]
  bearing_deg: 20.0
  yaw_deg: 45.0
  head_shift_m: 0.1
  head_turn_deg: 5.0
  focal_scale: [0.8, 1.2]
duration: 5.0
seed: 0
