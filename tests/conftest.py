import pytest

from shared.model.geometry import World
from shared.model.params import ModelParams


@pytest.fixture(scope="session")
def params() -> ModelParams:
    return ModelParams()


@pytest.fixture(scope="session")
def world(params) -> World:
    return World(params)
