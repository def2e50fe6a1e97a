"""Which pushes the arms may make: the pushed face looks towards them, and
neither arm reaches across to the other's side."""

import numpy as np

from push_servo.park.arms_side import arms_side_predicate

# Object coordinates (m) to pixels: 1 px per mm, the box centre at
# (320, 240); object +y is image +y.
H_IO = np.array([[1000.0, 0.0, 320.0], [0.0, 1000.0, 240.0], [0.0, 0.0, 1.0]])
# The arms' markers 0.6 m apart, on the object's -y side (image top).
P_ARMS = np.array([[20.0, 0.0], [620.0, 0.0]])
# Pushing the -y face (outward normal -y, towards the arms): motion +y.
Y_OBJ = np.array([0.0, 1.0])


def test_the_pushed_face_must_look_towards_the_arms():
    dut = arms_side_predicate(H_IO=H_IO, p_arms=P_ARMS, cone_deg=60.0)
    assert dut(y_obj=Y_OBJ)
    assert not dut(y_obj=-Y_OBJ)  # The far face.
    assert not dut(y_obj=np.array([1.0, 0.0]))  # A side face, 90 deg off.


def test_both_points_far_on_one_side_send_an_arm_across():
    dut = arms_side_predicate(
        H_IO=H_IO, p_arms=P_ARMS, cone_deg=60.0, max_cross=0.1
    )
    # Shared: one point on each side of the midpoint (x = 0 here).
    assert dut(y_obj=Y_OBJ, p_left=[-0.15, -0.15], p_right=[0.15, -0.15])
    # Both within 0.1 of the marker spacing (6 cm) past the midpoint.
    assert dut(y_obj=Y_OBJ, p_left=[0.05, -0.15], p_right=[0.25, -0.15])
    # Both beyond that on the second marker's side: the first arm crosses.
    assert not dut(y_obj=Y_OBJ, p_left=[0.07, -0.15], p_right=[0.25, -0.15])
    assert not dut(y_obj=Y_OBJ, p_left=[-0.25, -0.15], p_right=[-0.07, -0.15])
    # Unchecked without max_cross.
    loose = arms_side_predicate(H_IO=H_IO, p_arms=P_ARMS, cone_deg=60.0)
    assert loose(y_obj=Y_OBJ, p_left=[0.2, -0.15], p_right=[0.25, -0.15])
