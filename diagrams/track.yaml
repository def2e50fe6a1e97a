# P2 sec. III-F, reproduced on one iiwa: the tool marker tracks a circle of
# radius 0.2 m given in the 3-D visual space, while the stereo head's true
# pose changes at t = 4 s and t = 7 s (the controller is not told).
duration: 10.0
seed: 0
box:
  enabled: false
arms:
  - name: iiwa_left
    base_xy_yaw: [0.0, 0.0, 0.0]
    q0: [0.3804, 0.345, 0.0, -1.3621, 0.0, 1.4343, 0.0]
    tool: package://push_servo/tools/pusher_tool_left.sdf
track:
  centre: [0.5, 0.0, 0.4]
  radius: 0.2
  omega: 1.0
stereo_head:
  moves:
    - time: 4.0
      rotation_deg: [6.0, 0.0, 4.0]
      translation: [0.0, 0.04, 0.0]
    - time: 7.0
      rotation_deg: [0.0, -5.0, -6.0]
      translation: [0.03, -0.03, 0.02]
controller:
  rig_error: 0.05
  inertia_error: 0.2
  rotation_prior_error_deg: 10.0
  # Pairs in the rotation estimator's window, 15 mm of tool path apart
  # (push_servo/track/diagram.py): about 0.3 m of the circle.
  rotation_window: 20
