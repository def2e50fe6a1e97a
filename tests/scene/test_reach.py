"""Both fingertips reach the pushing positions around the box.

The pushing positions are fingertip centres one fingertip radius outside
the box's side faces, at half the box height, sampled along each face, for
the box at its default start and goal poses. Each is checked with Drake's
``InverseKinematics`` (tool vertical) on the arm's nominal model.
"""

import numpy as np
import pytest

from push_servo.scene.arm_ik import solve_fingertip_ik
from push_servo.scene.builder import MakeArmControlPlant, X_WBase, X_WBox
from push_servo.scene.scenario import Scenario

FINGERTIP_RADIUS = 0.02


def pushing_positions(*, box_xy_yaw, size, per_face=5, margin=0.04):
    """Fingertip centres along each face: a dict face -> (n, 3) array, and
    the faces' outward normals in the world."""
    X_WB = X_WBox(xy_yaw=box_xy_yaw, height=size[2])
    hx, hy = size[0] / 2, size[1] / 2
    faces = {
        "+x": ([1, 0], hy),
        "-x": ([-1, 0], hy),
        "+y": ([0, 1], hx),
        "-y": ([0, -1], hx),
    }
    out, normals = {}, {}
    for name, (n, half) in faces.items():
        n = np.array([*n, 0.0])
        t = np.array([-n[1], n[0], 0.0])
        depth = hx if n[0] else hy
        s = np.linspace(-half + margin, half - margin, per_face)
        p_B = (depth + FINGERTIP_RADIUS) * n + s[:, None] * t
        out[name] = np.array([X_WB @ p for p in p_B])
        normals[name] = X_WB.rotation() @ n
    return out, normals


@pytest.fixture(scope="module")
def arms():
    scenario = Scenario()
    return scenario, [
        (arm, MakeArmControlPlant(arm_config=arm)) for arm in scenario.arms
    ]


@pytest.mark.parametrize("pose", ["start", "goal"])
def test_arms_reach_the_face_that_looks_towards_them(arms, pose):
    """Pushes are made on the face that looks towards the robots. Each
    arm reaches every position of that face on its own side of the box
    centre (plus a 5 cm overlap), so both pushing points are reached."""
    scenario, plants = arms
    box_xy_yaw = getattr(scenario.box, pose)
    positions, normals = pushing_positions(
        box_xy_yaw=box_xy_yaw, size=scenario.box.size, per_face=7
    )
    rear = min(normals, key=lambda f: normals[f][0])
    for arm, plant in plants:
        X_WA = X_WBase(xy_yaw=arm.base_xy_yaw)
        side = np.sign(arm.base_xy_yaw[1])
        targets = [
            p for p in positions[rear] if side * (p[1] - box_xy_yaw[1]) >= -0.05
        ]
        assert len(targets) >= 4
        missed = [
            np.round(p_WF, 3).tolist()
            for p_WF in targets
            if not solve_fingertip_ik(
                plant=plant, p_WF=p_WF, X_WBase=X_WA
            ).success
        ]
        assert not missed, f"{arm.name} does not reach {missed} ({pose})"


def test_out_of_reach_is_reported(arms):
    """The check can fail: a point 1.2 m from the base is not reached."""
    _, plants = arms
    arm, plant = plants[0]
    result = solve_fingertip_ik(
        plant=plant,
        p_WF=[1.2, arm.base_xy_yaw[1], 0.075],
        X_WBase=X_WBase(xy_yaw=arm.base_xy_yaw),
    )
    assert not result.success
