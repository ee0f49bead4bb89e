"""The collector's pace during a run: raised within the block, as it was after, never lowered."""

import gc

import pytest

from shared.runtime.collector import fewer_collections


@pytest.fixture
def thresholds():
    before = gc.get_threshold()
    yield
    gc.set_threshold(*before)


def test_raises_the_young_threshold_within_and_restores_it_after(thresholds):
    gc.set_threshold(700, 10, 10)
    with fewer_collections(50_000):
        assert gc.get_threshold() == (50_000, 10, 10)
    assert gc.get_threshold() == (700, 10, 10)


def test_restores_it_when_the_block_raises(thresholds):
    gc.set_threshold(700, 9, 8)
    with pytest.raises(RuntimeError), fewer_collections(50_000):
        raise RuntimeError("a failed run")
    assert gc.get_threshold() == (700, 9, 8)


@pytest.mark.parametrize("setting", [(0, 10, 10), (200_000, 10, 10)])
def test_leaves_a_disabled_or_sparser_collector_alone(thresholds, setting):
    gc.set_threshold(*setting)
    with fewer_collections(50_000):
        assert gc.get_threshold() == setting
    assert gc.get_threshold() == setting


def test_refuses_a_threshold_below_one():
    with pytest.raises(ValueError, match="at least 1"):
        with fewer_collections(0):
            pass
