"""The perception's lane queries, against the rule they implement, whatever the order of the records."""

import numpy as np

from shared.model.geometry import MOVEMENTS
from shared.model.perception import Perception
from shared.model.records import VehicleRecord as R


def _inbound_leader(world, records, path, s):
    """The rule: of the vehicles of ``path``'s inbound lane not yet wholly on their outbound lane,
    with fronts beyond ``s`` and bodies that can still touch ``path``, the first in (front, speed,
    id, movement) order."""
    length = world.params.vehicle_length_m
    found = []
    for r in records:
        other = world.paths[(r.lane_in, r.movement)]
        if r.lane_in != path.lane_in or r.s_m >= other.s_exit + length or r.s_m <= s:
            continue
        if r.s_m < path.divergence_from[r.movement]:
            found.append((r.s_m, r.speed_mps, r.vehicle_id, r.movement))
    return min(found)[:3] if found else None


def _leader(world, records, path, s):
    """The rule of ``leader_on``: the inbound leader, or the first vehicle beyond ``s`` on the
    path's outbound lane (measured along it) where that one is nearer."""
    best = _inbound_leader(world, records, path, s)
    jh = world.params.junction_half_m
    u = jh + (s - path.s_exit)
    outs = []
    for r in records:
        other = world.paths[(r.lane_in, r.movement)]
        if other.lane_out == path.lane_out and r.s_m >= other.s_exit:
            outs.append((jh + (r.s_m - other.s_exit), r.speed_mps, r.vehicle_id))
    beyond = sorted(e for e in outs if e[0] > u)
    if beyond:
        cand_s = path.s_exit + (beyond[0][0] - jh)
        if best is None or cand_s < best[0]:
            best = (cand_s, beyond[0][1], beyond[0][2])
    return best


def _scene(world, rng, n):
    """Vehicles on random paths, queued, in the junction and leaving; some at equal fronts."""
    paths = list(world.paths.values())
    out = []
    for vid in range(n):
        path = paths[int(rng.integers(len(paths)))]
        s = float(rng.uniform(path.s_entry - 60.0, path.s_exit + 20.0))
        out.append(R(vid, path.lane_in, path.movement, s, float(rng.choice([0.0, 5.0, 10.0])), 0.0, None))
    for k in range(0, n - 1, 7):  # a front shared with another vehicle of the same lane
        a = out[k]
        out[k + 1] = R(out[k + 1].vehicle_id, a.lane_in, str(rng.choice(MOVEMENTS)), a.s_m, 0.0, 0.0, None)
    return out


def test_leaders_and_blocks_are_the_rule_whatever_the_order_of_the_records(world):
    """Built from the records in id order, reversed or shuffled, the perception answers every
    leader and blocked query alike, and every leader is the rule's: ties of fronts broken by
    speed, id and movement."""
    rng = np.random.default_rng(21)
    p = world.params
    for _ in range(60):
        records = _scene(world, rng, int(rng.integers(1, 50)))
        shuffled = list(records)
        rng.shuffle(shuffled)
        views = [Perception(records, world), Perception(records[::-1], world), Perception(shuffled, world)]
        for path in world.paths.values():
            near = [r.s_m - d for r in records if r.lane_in == path.lane_in for d in (0.0, 1e-3)]
            for s in [*rng.uniform(path.s_entry - 70.0, path.s_exit + 20.0, 6), *near]:
                s = float(s)
                answers = {view.leader_on(path, s) for view in views}
                assert len(answers) == 1
                blocked = {
                    view.blocked(path.lane_in, s, p.standstill_gap_m + 1.0, p.stopped_speed_mps) for view in views
                }
                assert len(blocked) == 1
                assert answers.pop() == _leader(world, records, path, s)
