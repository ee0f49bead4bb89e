"""The search's draws in blocks are the Generator's own, value for value, and leave its stream alike."""

import numpy as np
import pytest

from shared.strategies.mcts.draws import FIRST_BLOCK, Draws


def _pair(seed: int, buffered: int) -> tuple[np.random.Generator, np.random.Generator]:
    """Two generators in one state; ``buffered`` small draws first (an odd count leaves a 32-bit half kept)."""
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    for _ in range(buffered):
        a.integers(5)
        b.integers(5)
    return a, b


@pytest.mark.parametrize("trial", range(40))
def test_draws_are_the_generators_and_leave_its_state(trial):
    meta = np.random.default_rng([7, trial])
    ref, rng = _pair(int(meta.integers(2**62)), int(meta.integers(3)))
    draws = Draws(rng, int(meta.integers(1, 3000)))
    # long enough to run through several blocks on some trials
    for _ in range(int(meta.integers(0, 5 * FIRST_BLOCK))):
        if meta.random() < 0.6:
            assert draws.random() == ref.random()
        else:
            # small ranges as the search uses, and large ones where Lemire's rejection is frequent
            n = int(meta.integers(1, 9)) if meta.random() < 0.8 else int(meta.integers(2**31, 2**32 + 1))
            assert draws.integers(n) == int(ref.integers(n)), n
    draws.close()
    assert rng.bit_generator.state == ref.bit_generator.state
    assert rng.random() == ref.random() and rng.integers(7) == ref.integers(7)


def test_close_twice_and_draw_after_close():
    ref, rng = _pair(3, 1)
    draws = Draws(rng, 1)  # a block per draw
    got = [draws.random(), draws.integers(3)]
    draws.close()
    draws.close()
    got += [draws.integers(4), draws.random()]
    draws.close()
    assert got == [ref.random(), int(ref.integers(3)), int(ref.integers(4)), ref.random()]
    assert rng.bit_generator.state == ref.bit_generator.state


def test_only_pcg64_and_ranges_numpy_draws_on_32_bits():
    with pytest.raises(TypeError):
        Draws(np.random.Generator(np.random.MT19937(1)))
    draws = Draws(np.random.default_rng(1))
    with pytest.raises(ValueError):
        draws.integers(0)
    with pytest.raises(ValueError):
        draws.integers(2**32 + 1)


@pytest.mark.parametrize("trial", range(10))
def test_random_at_least_is_the_comparison_of_random(trial):
    """Thresholds anywhere, on the top byte's bounds (k / 256) and just beside them."""
    meta = np.random.default_rng([11, trial])
    ref, rng = _pair(int(meta.integers(2**62)), int(meta.integers(3)))
    draws = Draws(rng, int(meta.integers(1, 300)))
    for _ in range(3000):
        k = int(meta.integers(0, 257))
        p = float(np.nextafter(k / 256, float(meta.integers(-1, 2)))) if meta.random() < 0.5 else meta.random()
        if meta.random() < 0.2:
            assert draws.integers(5) == int(ref.integers(5))
        assert draws.random_at_least(p) == (ref.random() >= p), p
    draws.close()
    assert rng.bit_generator.state == ref.bit_generator.state
