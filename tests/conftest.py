import pytest

from shared.geometry import World
from shared.params import ModelParams


@pytest.fixture(scope="session")
def params() -> ModelParams:
    return ModelParams()


@pytest.fixture(scope="session")
def world(params) -> World:
    return World(params)
