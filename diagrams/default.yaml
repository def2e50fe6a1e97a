# The default push_servo scenario. Every field is optional: what is not
# given here keeps the default of push_servo.scene.scenario.Scenario.
duration: 5.0
seed: 0
box:
  start: [0.52, 0.02, 93.0]
  goal: [0.74, 0.0, 90.0]
