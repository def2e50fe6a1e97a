"""Fixtures of the control tests."""

import pytest
from control_arms import add_chain, add_iiwa
from pydrake.multibody.plant import MultibodyPlant


@pytest.fixture(scope="session")
def iiwa():
    """(plant, instance) of a continuous plant holding one iiwa14."""
    plant = MultibodyPlant(0.0)
    instance = add_iiwa(plant=plant)
    plant.Finalize()
    return plant, instance


@pytest.fixture(scope="session")
def chain():
    """(plant, instance, link inertias) of the test chain."""
    plant = MultibodyPlant(0.0)
    instance, inertias = add_chain(plant=plant)
    plant.Finalize()
    return plant, instance, inertias


@pytest.fixture(params=["chain", "iiwa"])
def arm(request, chain, iiwa):
    """Both arms, as (plant, instance)."""
    if request.param == "chain":
        return chain[0], chain[1]
    return iiwa
