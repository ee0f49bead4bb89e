from collections.abc import Iterator

import pytest

from shared.model.geometry import World
from shared.model.params import ModelParams
from shared.model.table_cache import ENV_VAR


@pytest.fixture(scope="session", autouse=True)
def table_cache_dir(tmp_path_factory) -> Iterator[None]:
    """The tables' disk cache (shared.model.table_cache) in a directory of this session's, empty at
    its start: no test reads or writes the user's ~/.cache, and none depends on a cache warmed by
    an earlier session. Processes the tests start inherit it."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(ENV_VAR, str(tmp_path_factory.mktemp("table_cache")))
        yield


@pytest.fixture(scope="session")
def params() -> ModelParams:
    return ModelParams()


@pytest.fixture(scope="session")
def world(params) -> World:
    return World(params)
