"""The V2X channel between each sender and each receiver: loss, bursts, latency and range.

Off by default (:attr:`ChannelParams.ideal`): every message reaches every receiver it names in the
next tick, as rowsim always did. Switched on, each (message, receiver) pair is decided by
:meth:`Channel.send`, in this order:

1. **range** (``v2x_range_m`` > 0): a receiver farther than that from the sender never gets it;
2. **distance** (``v2x_prr_table``): received with the packet reception ratio of the table at the
   sender–receiver distance, linearly interpolated between its (m, PRR) points (flat beyond the
   ends); an independent draw per pair;
3. **loss** (``v2x_loss``): without bursts (``v2x_burst_ticks`` = 0) lost with that probability,
   an independent draw per pair; with bursts, lost while the directed link's Gilbert–Elliott
   chain is in its bad state — a two-state Markov chain stepped once per tick, with stationary
   loss ``v2x_loss`` and mean bad-state sojourn ``v2x_burst_ticks`` ticks;
4. **latency**: a message sent in tick j and not lost is in the receiver's inbox in tick
   j + 1 + ``v2x_latency_ticks`` + J, J uniform on 0 … ``v2x_jitter_ticks`` (a draw per pair).

Distances are between the positions at the start of the sending tick (the frames of tick j − 1:
what the sender decided on), the model's ground truth; infrastructure (the intersection manager)
stands at the junction's centre.

Every decision is a pure function of the run seed and a key — (purpose, tick, sender, receiver,
kind, sequence) for a pair's draws, (purpose, tick, sender, receiver) for a link's chain — through
:func:`keyed_uniform`, so it is the same whichever process takes it, in whichever order, on any
transport, or when a process redoes a failed one's tick. A link's chain is sampled lazily, only in
the ticks the link carries a message, with the n-step transition from the tick it was last sampled
(exact for a Markov chain: the same law as stepping it every tick); a :class:`Channel` keeps those
last states, so it must be shown every tick's messages in tick order — every process sees every
V2X message, so every process's :class:`Channel` holds the same states.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from shared.model.bounds import bounded, check_bounds
from shared.model.geometry import World
from shared.model.params import ConfigError
from shared.model.records import VehicleRecord

#: Draw purposes (the first element of every key).
DRAW_PRR, DRAW_LOSS, DRAW_JITTER, DRAW_LINK = 1, 2, 3, 4

#: A directed link's chain is taken as fresh (drawn from its stationary law) after this many
#: ticks unused: its n-step law is then within 1e-12 of the stationary one.
_FORGET_PROBABILITY = 1e-12

XY = tuple[float, float]


@dataclass(frozen=True)
class ChannelParams:
    """The V2X channel's parameters (flat names on the command line: ``--param v2x_loss=0.1``)."""

    v2x_loss: float = bounded(0.0, 0.0, 0.99)  # probability a message is lost to one receiver (the mean, with bursts)
    v2x_burst_ticks: float = bounded(
        0.0, 0.0, 1e6
    )  # mean burst length of the loss (ticks, >= 1); 0: independent losses
    #: packet reception ratio against distance: flat pairs m0, prr0, m1, prr1, … (m increasing); () none
    v2x_prr_table: tuple[float, ...] = ()
    v2x_range_m: float = bounded(0.0, 0.0, 1e5)  # receivers farther than this never get a message; 0: no limit
    v2x_latency_ticks: int = bounded(0, 0, 100)  # fixed delay on top of the usual next tick (ticks)
    v2x_jitter_ticks: int = bounded(0, 0, 100)  # plus a uniform delay of 0 … this many ticks (a draw per receiver)
    v2x_security_bytes: int = bounded(
        0, 0, 4096
    )  # per-message security overhead (IEEE 1609.2: ~70–140 B), in the byte counts
    v2x_capacity_bps: float = bounded(
        6e6, 1e3, 1e10
    )  # channel capacity for the load figures (bit/s; ITS-G5 at 10 MHz: 6 Mbit/s)

    @property
    def ideal(self) -> bool:
        """Nothing is lost or late: today's channel (the security bytes and capacity only count)."""
        return (
            self.v2x_loss == 0
            and not self.v2x_prr_table
            and self.v2x_range_m == 0
            and self.v2x_latency_ticks == 0
            and self.v2x_jitter_ticks == 0
        )

    @property
    def max_delay_ticks(self) -> int:
        """The most ticks a delivery can be late by."""
        return self.v2x_latency_ticks + self.v2x_jitter_ticks

    def validate(self) -> ChannelParams:
        """Itself, checked; :class:`ConfigError` naming the parameter if out of range."""
        check_bounds(self)  # each field's range (docs/parameters.md); then what ties them together
        b = self.v2x_burst_ticks
        _check(b == 0 or b >= 1, "v2x_burst_ticks", "0 or in [1, 1e6]", b)
        if b > 0:
            need = self.v2x_loss / (1 - self.v2x_loss)
            _check(b >= need, "v2x_burst_ticks", f">= v2x_loss/(1 − v2x_loss) = {need:g} for this loss", b)
        _check_table(self.v2x_prr_table)
        return self


def _is_number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check(ok: bool, name: str, want: str, got: object) -> None:
    if not ok:
        raise ConfigError(f"{name} must be {want}, got {got!r}")


def _check_table(t: tuple[float, ...]) -> None:
    if not t:
        return
    if not isinstance(t, tuple) or len(t) % 2 or not all(_is_number(x) and math.isfinite(x) for x in t):
        raise ConfigError(f"v2x_prr_table must be finite (m, PRR) pairs m0,prr0,m1,prr1,…, got {t!r}")
    ms, prrs = t[0::2], t[1::2]
    if ms[0] < 0 or any(b <= a for a, b in zip(ms, ms[1:])):
        raise ConfigError(f"v2x_prr_table's distances must be >= 0 and increasing, got {ms!r}")
    if not all(0 <= p <= 1 for p in prrs):
        raise ConfigError(f"v2x_prr_table's reception ratios must be in [0, 1], got {prrs!r}")


def keyed_uniform(seed: int, *key: int | str) -> float:
    """A uniform draw in [0, 1) that depends only on the run ``seed`` and ``key`` (BLAKE2b of
    both: 53 bits). The channel's counterpart of :func:`shared.model.demand.stream`, cheap enough
    for one draw per message and receiver."""
    text = "/".join(str(x) for x in (seed, *key)).encode()
    h = int.from_bytes(hashlib.blake2b(text, digest_size=8).digest(), "little")
    return (h >> 11) * (1.0 / (1 << 53))


def prr_at(table: Sequence[float], distance_m: float) -> float:
    """The packet reception ratio of ``table`` (flat m, PRR pairs) at ``distance_m``: linear
    between points, the end values beyond them."""
    ms, prrs = table[0::2], table[1::2]
    if distance_m <= ms[0]:
        return float(prrs[0])
    for i in range(1, len(ms)):
        if distance_m <= ms[i]:
            f = (distance_m - ms[i - 1]) / (ms[i] - ms[i - 1])
            return float(prrs[i - 1] + f * (prrs[i] - prrs[i - 1]))
    return float(prrs[-1])


@dataclass(frozen=True)
class GilbertElliott:
    """A two-state loss chain (good: received, bad: lost), per tick: ``p_bad`` the stationary
    probability of the bad state (the mean loss), ``burst_ticks`` its mean sojourn (ticks)."""

    p_bad: float
    burst_ticks: float

    @property
    def leave_bad(self) -> float:
        """P(bad → good) in one tick."""
        return 1.0 / self.burst_ticks

    @property
    def enter_bad(self) -> float:
        """P(good → bad) in one tick."""
        return self.p_bad / (1 - self.p_bad) * self.leave_bad

    @property
    def memory(self) -> float:
        """The chain's second eigenvalue, 1 − P(g→b) − P(b→g): P^n's distance from stationary is ∝ it^n."""
        return 1.0 - self.enter_bad - self.leave_bad

    def bad_after(self, was_bad: bool, n_ticks: int) -> float:
        """P(bad) ``n_ticks`` ticks after a tick in state ``was_bad``."""
        decay = self.memory**n_ticks
        return self.p_bad + ((1.0 if was_bad else 0.0) - self.p_bad) * decay

    @property
    def forget_ticks(self) -> int:
        """After this many ticks unused, a link restarts from the stationary law."""
        lam = abs(self.memory)
        if lam < 1e-300:
            return 1
        return max(1, math.ceil(math.log(_FORGET_PROBABILITY) / math.log(lam))) if lam < 1 else 1 << 62


def positions(records: Iterable[VehicleRecord], world: World) -> dict[int, XY]:
    """Each vehicle's front-centre position (m) from its ground-truth record."""
    out: dict[int, XY] = {}
    for r in records:
        x, y, _ = world.path(r.lane_in, r.movement).pose_at(r.s_m)
        out[r.vehicle_id] = (x, y)
    return out


#: where a negative (infrastructure) id stands: the junction's centre
INFRASTRUCTURE_XY: XY = (0.0, 0.0)


class Channel:
    """The channel of one run: decides each (message, receiver) pair, keeps the links' chains."""

    def __init__(self, params: ChannelParams, seed: int):
        self.params = params
        self.seed = seed
        p = params
        self.chain = GilbertElliott(p.v2x_loss, p.v2x_burst_ticks) if p.v2x_burst_ticks > 0 and p.v2x_loss > 0 else None
        self._links: dict[tuple[int, int], tuple[int, bool]] = {}  # (sender, receiver) -> (tick, bad)
        self._pruned_at = 0
        #: whether :meth:`send` reads the positions (a range, or a reception ratio by distance); read
        #: every tick by every node, so set once (the parameters are frozen)
        self.needs_positions: bool = p.v2x_range_m > 0 or bool(p.v2x_prr_table)

    def send(
        self, tick: int, sender: int, kind: str, seq: int, receivers: Sequence[int], where: Mapping[int, XY]
    ) -> list[int | None]:
        """For each receiver, the tick the message of ``tick`` reaches its inbox, or None if lost.
        ``where``: positions at the start of ``tick`` (only read if :attr:`needs_positions`)."""
        if self.params.ideal:
            return [tick + 1] * len(receivers)
        self._prune(tick)
        return [self._one(tick, sender, kind, seq, r, where) for r in receivers]

    def _one(self, tick: int, sender: int, kind: str, seq: int, r: int, where: Mapping[int, XY]) -> int | None:
        p = self.params
        if self.needs_positions:
            d = _distance(where, sender, r)
            if d is None or (p.v2x_range_m > 0 and d > p.v2x_range_m):
                return None
            if p.v2x_prr_table and keyed_uniform(self.seed, DRAW_PRR, tick, sender, r, kind, seq) >= prr_at(
                p.v2x_prr_table, d
            ):
                return None
        if self.chain is not None:
            if self.link_bad(tick, sender, r):
                return None
        elif p.v2x_loss > 0 and keyed_uniform(self.seed, DRAW_LOSS, tick, sender, r, kind, seq) < p.v2x_loss:
            return None
        delay = p.v2x_latency_ticks
        if p.v2x_jitter_ticks:
            u = keyed_uniform(self.seed, DRAW_JITTER, tick, sender, r, kind, seq)
            delay += min(int(u * (p.v2x_jitter_ticks + 1)), p.v2x_jitter_ticks)
        return tick + 1 + delay

    def link_bad(self, tick: int, sender: int, receiver: int) -> bool:
        """Whether the link sender → receiver is in its bad state in ``tick`` (ticks asked in
        non-decreasing order per link; the same answer for every message of one tick)."""
        chain = self.chain
        if chain is None:
            return False
        key = (sender, receiver)
        last = self._links.get(key)
        if last is not None and last[0] == tick:
            return last[1]
        if last is None or tick - last[0] > chain.forget_ticks:
            prob = chain.p_bad
        else:
            prob = chain.bad_after(last[1], tick - last[0])
        bad = keyed_uniform(self.seed, DRAW_LINK, tick, sender, receiver) < prob
        self._links[key] = (tick, bad)
        return bad

    def _prune(self, tick: int) -> None:
        """Forget links unused for longer than their memory (no effect on any decision)."""
        if self.chain is None or tick - self._pruned_at < 1000:
            return
        self._pruned_at = tick
        horizon = tick - self.chain.forget_ticks
        self._links = {k: v for k, v in self._links.items() if v[0] >= horizon}


def _distance(where: Mapping[int, XY], a: int, b: int) -> float | None:
    pa = where.get(a, INFRASTRUCTURE_XY if a < 0 else None)
    pb = where.get(b, INFRASTRUCTURE_XY if b < 0 else None)
    if pa is None or pb is None:
        return None
    return math.hypot(pa[0] - pb[0], pa[1] - pb[1])
