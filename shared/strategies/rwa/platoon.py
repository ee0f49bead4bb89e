"""RWA platoons (paper II.B.2: "consecutive vehicles with same drive intention will form a vehicle
platoon ... treated as a group, passing the junction in sequence"; issue 13). Pure helpers.

A lane head in the control zone invites its close followers (``platoon_invite``); each answers
with its intention (``platoon_join``); the longest run of them, in lane order, with the head's
intention — at most ``rwa_platoon_max`` - 1 — are its *members*. The head then talks to its
partners with ``platoon_query`` / ``platoon_reply``, which name the members; the pair is decided
with the platoon's extent (head front to last member's front) added to the head's zone length, so
that the platoon is classified as one body. A partner that holds "the head goes first" and can
still yield also yields to every member (it tells each one: ``platoon_assign``); the members
never negotiate with it. See docs/model.md, "RWA", for each rule and why it is safe.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.params import ModelParams
from shared.model.perception import Perception
from shared.protocol.statecodec import register


@dataclass(frozen=True)
class OwnPlatoon:
    """A lane head's own platoon: whom it invited (lane order), who answered with which intention,
    and, once formed, its members (lane order; empty: a platoon of one)."""

    candidates: tuple[int, ...] = ()
    since: int = -1  # the tick of the invitations
    joined: tuple[tuple[int, str], ...] = ()  # (candidate, its movement), in order of answer
    formed: bool = False
    members: tuple[int, ...] = ()
    deferred: tuple[int, ...] = ()  # partners whose intent query is answered once it is formed


register(OwnPlatoon, "rwa.own_platoon", version=1)


def close_followers(view: Perception, head: int, n: int, headway_s: float, p: ModelParams) -> tuple[int, ...]:
    """Up to ``n`` vehicles behind ``head`` in its inbound lane, nearest first, each with its front
    within g0 + 1 m + ``headway_s`` × its speed of the rear of the one ahead (the chain stops at
    the first that is not)."""
    me = view.records[head]
    behind = sorted(
        (r for r in view.records.values() if r.lane_in == me.lane_in and r.s_m < me.s_m and not r.past_line),
        key=lambda r: -r.s_m,
    )
    out: list[int] = []
    rear = me.s_m - p.vehicle_length_m
    for r in behind[:n]:
        if rear - r.s_m > p.standstill_gap_m + 1.0 + headway_s * r.speed_mps:
            break
        out.append(r.vehicle_id)
        rear = r.s_m - p.vehicle_length_m
    return tuple(out)


def members_of(movement: str, candidates: tuple[int, ...], joined: tuple[tuple[int, str], ...]) -> tuple[int, ...]:
    """The longest run of ``candidates``, in order, that answered with ``movement``."""
    said = dict(joined)
    out: list[int] = []
    for c in candidates:
        if said.get(c) != movement:
            break
        out.append(c)
    return tuple(out)


def tail_m(view: Perception, head: int, members: tuple[int, ...]) -> float:
    """The platoon's extent behind its head's front: to its last member's front still seen (m)."""
    fronts = [view.records[f].s_m for f in members if f in view.records]
    if not fronts or head not in view.records:
        return 0.0
    return max(0.0, view.records[head].s_m - min(fronts))
