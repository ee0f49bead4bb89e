"""AIM's intersection manager as a strategy's infrastructure (``base.Manager``): V2I messages in,
replies out, over the pure :class:`~shared.strategies.reservations.ReservationGrid`.

Once a tick (``serve``), with the messages vehicles sent to ``MANAGER_ID`` during the tick before,
in this order: every ``aim_done`` releases its sender's reservation (by vehicle id); intervals
that ended are expired; the ``aim_request`` s are served first come first served in (tick,
vehicle id) order — the grid sorts them, whatever order the wire delivered them in — each
answered to its sender, ``aim_confirm`` (the arrival booked) or ``aim_reject`` (the reason). A
message of another kind, or from a sender that is no vehicle (a negative id), is dropped and
reported. Pure and deterministic: the same inboxes give the same replies. Its state is never
checkpointed: the manager is not taken over, its failure fails the run (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Sequence

from shared.model.geometry import World
from shared.strategies.aim.bodies import AimConfirm, AimDone, AimReject, AimRequest
from shared.strategies.aim.params import AimParams
from shared.strategies.base import ManagerStep, Message, Outgoing
from shared.strategies.reservations import Request, ReservationGrid


class AimManager:
    """The reservation grid of one run behind its V2I messages."""

    def __init__(self, world: World, params: AimParams):
        self.grid = ReservationGrid(world.params, params, world=world)

    def serve(self, tick: int, t_s: float, inbox: Sequence[Message]) -> ManagerStep:
        """Replies to the messages of tick ``tick`` − 1, served at ``t_s`` (s): the start of tick ``tick``."""
        requests, done, dropped = [], set(), []
        for m in inbox:
            body = m.body
            if m.sender < 0:
                dropped.append(m.kind)
            elif isinstance(body, AimRequest):
                requests.append(
                    Request(m.sender, body.lane_in, body.movement, body.arrival_s, body.arrival_speed_mps, t_s)
                )
            elif isinstance(body, AimDone):
                done.add(m.sender)
            else:
                dropped.append(m.kind)
        for vid in sorted(done):
            self.grid.release(vid)
        self.grid.expire(t_s)
        replies = []
        for d in self.grid.serve(requests):
            to = (d.request.vehicle_id,)
            if d.reservation is not None:
                replies.append(Outgoing(to, AimConfirm(d.reservation.arrival_s, d.reservation.arrival_speed_mps)))
            else:
                replies.append(Outgoing(to, AimReject(d.reason.value)))
        return ManagerStep(tuple(replies), tuple(dropped))
