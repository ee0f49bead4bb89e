"""A golden trace: four vehicles at an empty intersection under RWA, like the paper's Fig. 1.

Scene (ids in arrival order): 0 straight from S (lane 5) and 1 left from E (lane 3) and 2 right
from N (lane 1), all arriving at 0.05 s; 3 straight from W (lane 7) arriving at 1.05 s. Straight
vehicles drive at 10 m/s and reach the control zone (97 m before the line) after about 10 s;
turning ones at 5 m/s after about 20 s.
"""

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
from shared.model.demand import Arrival
from shared.protocol.messages import decode

SCENE = [Arrival(0, 5, "S", 0.05), Arrival(1, 3, "L", 0.05), Arrival(2, 1, "R", 0.05), Arrival(3, 7, "S", 1.05)]


def play(strategy):
    log = []

    def tap(d):
        if "/v2x/" in d.topic:
            m = decode(d.payload)
            log.append((m.tick, m.sender, m.kind, m.receivers, m.body))

    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=0, duration_s=60, agents=1)
    rec = run_inprocess(cfg, arrivals=SCENE, tap=tap)
    assert rec.safe
    order = [r.vehicle_id for r in sorted(rec.vehicles.values(), key=lambda r: r.enter_junction_s)]
    return rec, order, sorted(log)


def test_rwa_passing_order_and_messages():
    rec, order, log = play("rwa")
    assert log == [
        # t = 11.2 s: 3 enters the control zone; 0 and 3 are lane heads and 0 (smaller id) asks
        (112, 0, "intent_query", (3,), ("S",)),
        (113, 3, "intent_reply", (0,), ("S",)),
        # same intention, 0 nearer the conflict point: 3's image is in the forbidden area behind 0
        (114, 0, "row_assign", (3,), (0, "forbidden_rear")),
        # t = 20.2 s: the turning vehicles enter the zone. 0 is in the junction (asked by both);
        # 3 is the head of lane 7 (both have smaller ids, so both ask); 1 asks 2
        (202, 1, "intent_query", (0,), ("L",)),
        (202, 1, "intent_query", (2,), ("L",)),
        (202, 1, "intent_query", (3,), ("L",)),
        (202, 2, "intent_query", (0,), ("R",)),
        (202, 2, "intent_query", (3,), ("R",)),
        (203, 0, "intent_reply", (1,), ("S",)),
        (203, 0, "intent_reply", (2,), ("S",)),
        (203, 2, "intent_reply", (1,), ("R",)),
        (203, 3, "intent_reply", (1,), ("S",)),
        (203, 3, "intent_reply", (2,), ("S",)),
        # 0 is already in the junction: it goes first
        (204, 1, "row_assign", (0,), (0, "in_junction")),
        # left before right; 2's image lies alongside 1: forbidden, 2 yields
        (204, 1, "row_assign", (2,), (1, "overlap")),
        # straight before left; 1's image is far behind 3: free, 3 first, nothing binds
        (204, 1, "row_assign", (3,), (3, "free_rear")),
        # a right turn from N meets neither straight from S nor straight from W
        (204, 2, "row_assign", (0,), (-1, "none")),
        (204, 2, "row_assign", (3,), (-1, "none")),
        # each first vehicle tells its second when it has left the conflict zone
        (205, 0, "release", (3,), ()),
        (209, 0, "release", (1,), ()),
        (223, 3, "release", (1,), ()),
        (411, 1, "release", (2,), ()),
    ]
    assert order == [0, 3, 1, 2]
    # 3 follows 0 through the junction (eq. 1) once 0 is in it, instead of waiting for the
    # junction to empty as under RSS
    rss, rss_order, rss_log = play("rss")
    assert rss_order == [0, 3, 1, 2] and rss_log == []
    assert rec.vehicles[3].delay_s < rss.vehicles[3].delay_s - 0.5
    assert rec.vehicles[2].delay_s < rss.vehicles[2].delay_s
