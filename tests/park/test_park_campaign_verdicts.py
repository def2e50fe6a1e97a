"""failure_reason puts each failed episode in one class."""

import copy

import pytest

from push_servo.park.campaign import failure_reason, parked
from push_servo.park.phases import OUTCOME_TEXT, Outcome

_NONE = {"max_force_N": 0.0, "samples": 0}
_REPORT = {
    "success": False,
    "final_phase": "PUSH",
    "plan_status": "planned",
    "planned": True,
    "contacts": {
        "tool_box": {"max_force_N": 12.0, "samples": 900},
        "arm_box": dict(_NONE),
        "arm_arm": dict(_NONE),
        "arm_table": dict(_NONE),
    },
    "max_box_tilt_deg": 0.01,
    "features_lost_s": 0.0,
    "plan_prediction": {"converges": True},
}


def _report(**changes):
    report = copy.deepcopy(_REPORT)
    for key, value in changes.items():
        if key in report["contacts"]:
            report["contacts"][key] = {"max_force_N": 50.0, "samples": 3}
        else:
            report[key] = value
    return report


@pytest.mark.parametrize(
    "changes, reason",
    [
        (dict(success=True), None),
        (dict(final_phase="WAIT"), "features lost"),
        (dict(planned=False), "unpushable: no feasible"),
        (dict(arm_arm=True), "collision: an arm touched"),
        (dict(arm_box=True), "collision: an arm link"),
        (dict(max_box_tilt_deg=12.0), "the box tipped"),
        (dict(final_phase="TURN"), "turn:"),
        (dict(plan_prediction={"converges": False}), "unpushable: the"),
        (dict(final_phase="DONE"), "slip: parked in the image"),
        (dict(), "slip: the box did not follow"),
        (dict(outcome="running"), "timeout: still in PUSH"),
        (dict(outcome="running", features_lost_s=3.0), "timeout: still in"),
        (dict(outcome="running", final_phase="TURN"), "timeout: still in T"),
        (
            dict(outcome="running", plan_prediction={"converges": False}),
            "timeout: still in PUSH",
        ),
        (
            dict(outcome="stalled: the push made no progress"),
            "slip: the box did not follow",
        ),
        (
            dict(
                outcome=OUTCOME_TEXT[Outcome.PUSH_STALLED], features_lost_s=1.4
            ),
            "slip: the box did not follow",
        ),
        (
            dict(outcome=OUTCOME_TEXT[Outcome.PARKED], features_lost_s=1.4),
            "features lost",
        ),
        (
            dict(outcome=OUTCOME_TEXT[Outcome.APPROACH_BLOCKED]),
            "approach blocked",
        ),
        (dict(outcome=OUTCOME_TEXT[Outcome.FEATURES_LOST]), "features lost"),
        (
            dict(outcome=OUTCOME_TEXT[Outcome.FEATURES_LOST], arm_arm=True),
            "collision",
        ),
    ],
)
def test_each_failure_gets_its_class(changes, reason):
    dut = failure_reason(_report(**changes))
    if reason is None:
        assert dut is None
    else:
        assert dut.startswith(reason)


@pytest.mark.parametrize(
    "changes, expected",
    [
        (dict(), True),
        (dict(position=0.0101), False),
        (dict(yaw=-2.01), False),
        (dict(max_tilt=5.0), False),
        (dict(arm_arm=True), False),
        (dict(arm_table=True), False),
        (dict(arm_box=True), False),
        (dict(tool_box=True), True),  # the fingertips push the box
    ],
)
def test_parked_asks_for_the_pose_no_tilt_and_no_arm_contact(changes, expected):
    """Issue 14's 'parked': 1 cm, 2 deg, tilt under 5 deg and no arm
    collision (wide seed 1014 counted as parked with 4.9 kN of arm on arm
    in its push)."""
    report = _report(**{k: v for k, v in changes.items() if v is True})
    kwargs = dict(position=0.004, yaw=0.5, max_tilt=0.2)
    kwargs.update({k: v for k, v in changes.items() if v is not True})
    assert parked(contacts=report["contacts"], **kwargs) is expected
