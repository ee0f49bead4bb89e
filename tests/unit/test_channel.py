"""The V2X channel (shared/model/channel.py): its statistics match its parameters, its decisions
depend on nothing but the seed and the key, its parameters are checked.

Tolerances are 4 standard errors of the estimate (binomial for a loss rate, geometric for a mean
burst length, the Markov chain's variance-inflated one for a fraction of time in the bad state),
on fixed seeds: a test fails only if the model is wrong (or once in ~16 000 seeds)."""

from __future__ import annotations

import math

import pytest

from shared.config import RunConfig, parse_param
from shared.model.channel import Channel, ChannelParams, GilbertElliott, keyed_uniform, prr_at
from shared.model.geometry import World
from shared.model.params import ConfigError, ModelParams
from shared.protocol.delivery import Deliveries
from shared.protocol.messages import V2X

RECEIVERS = tuple(range(1, 201))


def losses(params: ChannelParams, ticks: int, seed: int = 3, every: int = 1) -> list[list[bool]]:
    """Per tick sent, for each receiver, whether the message of sender 0 was lost."""
    ch = Channel(params, seed)
    return [[at is None for at in ch.send(t, 0, "k", 0, RECEIVERS, {})] for t in range(1, ticks + 1, every)]


def test_independent_loss_rate_matches_its_parameter():
    for p in (0.01, 0.1, 0.3):
        lost = [x for row in losses(ChannelParams(v2x_loss=p), 500) for x in row]
        n = len(lost)
        assert abs(sum(lost) / n - p) < 4 * math.sqrt(p * (1 - p) / n), p


def runs_of_loss(seq: list[bool]) -> list[int]:
    """The lengths of the runs of consecutive losses in ``seq``."""
    out, run = [], 0
    for lost in seq:
        if lost:
            run += 1
        elif run:
            out.append(run)
            run = 0
    return out


@pytest.mark.parametrize("loss, burst", [(0.05, 1.0), (0.1, 5.0), (0.3, 3.0), (0.2, 1.5)])
def test_gilbert_elliott_loss_and_mean_burst_match_their_parameters(loss, burst):
    rows = losses(ChannelParams(v2x_loss=loss, v2x_burst_ticks=burst), 2000)
    per_link = [[row[i] for row in rows] for i in range(len(RECEIVERS))]  # one chain per receiver
    n = sum(len(s) for s in per_link)
    chain = GilbertElliott(loss, burst)
    lam = chain.memory
    # the mean of a two-state chain's indicator: variance pi(1-pi)/n times (1+lam)/(1-lam)
    se_rate = math.sqrt(loss * (1 - loss) / n * (1 + lam) / (1 - lam))
    assert abs(sum(map(sum, per_link)) / n - loss) < 4 * se_rate
    runs = [r for s in per_link for r in runs_of_loss(s)]
    # a bad-state sojourn is geometric with success probability 1/burst: sd sqrt(1-q)/q
    q = 1 / burst
    se_burst = math.sqrt(1 - q) / q / math.sqrt(len(runs)) if burst > 1 else 0.0
    assert abs(sum(runs) / len(runs) - burst) <= 4 * se_burst + 1e-12


def test_every_message_of_a_tick_on_a_link_shares_the_chain_state():
    ch = Channel(ChannelParams(v2x_loss=0.3, v2x_burst_ticks=4), 9)
    for t in range(1, 300):
        first = ch.send(t, 0, "a", 0, (1,), {})
        assert ch.send(t, 0, "b", 1, (1,), {}) == first


def test_lazy_sampling_has_the_law_of_a_chain_stepped_every_tick():
    """A link used every 3rd tick: P(lost at t+3 | lost at t) is the 3-step transition."""
    loss, burst = 0.2, 4.0
    rows = losses(ChannelParams(v2x_loss=loss, v2x_burst_ticks=burst), 6000, seed=5, every=3)
    pairs = [(a[i], b[i]) for a, b in zip(rows, rows[1:]) for i in range(len(RECEIVERS))]
    after_loss = [b for a, b in pairs if a]
    want = GilbertElliott(loss, burst).bad_after(True, 3)
    n = len(after_loss)
    assert abs(sum(after_loss) / n - want) < 4 * math.sqrt(want * (1 - want) / n)
    assert abs(want - loss) > 0.1  # the 3-step law still remembers: the check above has teeth


def test_a_link_forgets_after_its_memory():
    chain = GilbertElliott(0.2, 5.0)
    assert abs(chain.bad_after(True, chain.forget_ticks) - chain.p_bad) < 1e-11
    assert abs(chain.bad_after(True, 1) - (1 - chain.leave_bad)) < 1e-12


def test_jitter_is_uniform_and_latency_fixed():
    p = ChannelParams(v2x_latency_ticks=2, v2x_jitter_ticks=3)
    ch = Channel(p, 1)
    delays = [at - t - 1 for t in range(1, 201) for at in ch.send(t, 0, "k", 0, RECEIVERS, {}) if at is not None]
    n = len(delays)
    assert n == 200 * len(RECEIVERS) and min(delays) == 2 and max(delays) == 5
    for d in range(2, 6):
        share = delays.count(d) / n
        assert abs(share - 0.25) < 4 * math.sqrt(0.25 * 0.75 / n), d


def test_reception_table_and_range():
    table = (0.0, 1.0, 100.0, 0.9, 300.0, 0.5)
    assert prr_at(table, 0) == 1.0 and prr_at(table, 50) == pytest.approx(0.95)
    assert prr_at(table, 200) == pytest.approx(0.7) and prr_at(table, 1000) == 0.5
    where = {0: (0.0, 0.0), **{r: (200.0, 0.0) for r in RECEIVERS}}
    ch = Channel(ChannelParams(v2x_prr_table=table), 2)
    got = [at is not None for t in range(1, 301) for at in ch.send(t, 0, "k", 0, RECEIVERS, where)]
    assert abs(sum(got) / len(got) - 0.7) < 4 * math.sqrt(0.21 / len(got))
    ranged = Channel(ChannelParams(v2x_range_m=150.0), 2)
    near = {0: (0.0, 0.0), 1: (149.0, 0.0), 2: (151.0, 0.0)}
    assert ranged.send(1, 0, "k", 0, (1, 2, 3, -1), near) == [2, None, None, 2]  # 3: nowhere; -1: the centre


def test_decisions_depend_only_on_the_seed_and_the_key():
    p = ChannelParams(v2x_loss=0.3, v2x_burst_ticks=2, v2x_jitter_ticks=2)
    a, b = Channel(p, 4), Channel(p, 4)
    ra = {t: a.send(t, 0, "k", 0, RECEIVERS, {}) for t in range(1, 50)}
    # the other channel sees the receivers in reverse order, and only every other one of them
    for t in range(1, 50):
        got = dict(zip(RECEIVERS[::-2], b.send(t, 0, "k", 0, RECEIVERS[::-2], {})))
        assert all(ra[t][r - 1] == v for r, v in got.items())
    assert Channel(p, 5).send(1, 0, "k", 0, RECEIVERS, {}) != ra[1]
    assert keyed_uniform(1, 2, "a") == keyed_uniform(1, 2, "a") != keyed_uniform(1, 2, "b")


def test_the_ideal_channel_delivers_everything_next_tick():
    assert ChannelParams().ideal
    assert Channel(ChannelParams(), 1).send(7, 0, "k", 0, RECEIVERS, {}) == [8] * len(RECEIVERS)
    assert ChannelParams(v2x_security_bytes=100).ideal  # overhead only counts


def test_deliveries_hold_a_late_message_until_it_is_due():
    d = Deliveries(ChannelParams(v2x_latency_ticks=2), 1, World(ModelParams()), lambda r: r >= 0)
    m = V2X("k", 1, 5, (1, 2, -1), 0, ())
    d.admit(1, [m], lambda: ())
    d.admit(1, [m], lambda: ())  # a tick is admitted once: a redone tick changes nothing
    assert d.due(2) == {} and d.due(4) == {1: [m], 2: [m]}
    with pytest.raises(RuntimeError):
        d.admit(3, [], lambda: ())  # tick 2 skipped
    d.forget_before(5)
    assert d.due(4) == {}


@pytest.mark.parametrize(
    "flat",
    [
        {"v2x_loss": 1.0},
        {"v2x_loss": -0.1},
        {"v2x_burst_ticks": 0.5},
        {"v2x_loss": 0.6, "v2x_burst_ticks": 1.0},  # P(good -> bad) would exceed 1
        {"v2x_range_m": -1.0},
        {"v2x_latency_ticks": -1},
        {"v2x_jitter_ticks": 101},
        {"v2x_security_bytes": -5},
        {"v2x_capacity_bps": 0.0},
        {"v2x_prr_table": (0.0, 1.0, 100.0)},
        {"v2x_prr_table": (100.0, 1.0, 50.0, 0.5)},
        {"v2x_prr_table": (0.0, 1.2)},
        {"v2x_loss": "0.1"},  # a configuration file's string, not a number
        {"v2x_range_m": float("nan")},
        {"v2x_latency_ticks": True},
    ],
)
def test_bad_channel_parameters_are_refused(flat):
    with pytest.raises(ConfigError, match=next(iter(flat)).split("_table")[0]):
        RunConfig().with_params(flat).validate()


def test_channel_parameters_on_the_command_line_and_in_configurations():
    assert parse_param("v2x_loss", "0.1") == 0.1
    assert parse_param("v2x_latency_ticks", "2") == 2
    assert parse_param("v2x_prr_table", "0,1,100,0.9") == (0.0, 1.0, 100.0, 0.9)
    cfg = RunConfig().with_params({"v2x_loss": 0.1, "v2x_prr_table": (0.0, 1.0, 100.0, 0.9)}).validate()
    assert cfg.channel.v2x_loss == 0.1 and not cfg.channel.ideal
    back = RunConfig.from_dict(cfg.to_dict())
    assert back == cfg
    old = cfg.to_dict()
    old["model"] = {k: v for k, v in old["model"].items() if not k.startswith("v2x_")}  # before the channel
    assert RunConfig.from_dict(old).channel == ChannelParams()


@pytest.mark.parametrize("strategy", ["rwa", "mcts", "aim"])
def test_a_strategy_allows_for_the_channel_s_largest_delay_unless_told_otherwise(strategy):
    """``<strategy>_channel_delay_ticks`` = -1 (the default) follows the run's channel: its largest
    delay, latency plus jitter; 0 over the ideal channel; a value given is kept as it is."""
    late = ChannelParams(v2x_latency_ticks=2, v2x_jitter_ticks=1)
    assert RunConfig(strategy=strategy).params.channel_delay_ticks == 0
    assert RunConfig(strategy=strategy, channel=late).params.channel_delay_ticks == 3
    given = RunConfig(strategy=strategy, channel=late).with_params({f"{strategy}_channel_delay_ticks": 1})
    assert given.params.channel_delay_ticks == 1
    assert given.strategy_params[strategy].channel_delay_ticks == 1


def test_a_channel_too_slow_for_mcts_rounds_is_a_clear_error():
    """A round every 10 ticks cannot wait 9 ticks for its states and still leave a tick."""
    cfg = RunConfig(strategy="mcts", channel=ChannelParams(v2x_latency_ticks=9))
    with pytest.raises(ConfigError, match="mcts_channel_delay_ticks"):
        cfg.validate()
