"""Fixtures of the design tests."""

import pytest

from hsmc import systems


@pytest.fixture(scope="session")
def pendubot():
    return systems.get("pendubot")


@pytest.fixture(scope="session")
def furuta():
    return systems.get("furuta")


@pytest.fixture(scope="session")
def quadrotor():
    return systems.get("quadrotor-stand")
