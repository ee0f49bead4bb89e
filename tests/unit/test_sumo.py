"""SUMO's junction models on rowsim's demand (``rowsim.sumo``): same arrivals, SPEC geometry,
rowsim's delay, and a short run of every junction model. Skipped without ``eclipse-sumo``."""

from __future__ import annotations

import math
import sys

import pytest

from rowsim.sumo import JUNCTION_TYPES, SumoMissing, geometry_params, run_sumo, sumo_available
from rowsim.sumo.binaries import sumo_home
from rowsim.sumo.convert import conflict_kind, is_opposing_left
from rowsim.sumo.demand import read_routes
from rowsim.sumo.files import write_outputs
from rowsim.sumo.network import build_network, connection_shape, read_network, rowsim_paths
from rowsim.sumo.outputs import count_log_warnings, read_tripinfo
from shared.model.demand import Arrival, generate
from shared.model.geometry import World
from shared.model.params import ModelParams

needs_sumo = pytest.mark.skipif(not sumo_available(), reason="eclipse-sumo is not installed (pip install -e '.[sumo]')")

SEED, RATE, DURATION_S, DRAIN_S = 1, 400.0, 120.0, 300.0


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One short run per junction model, SUMO's files kept (computed on first use)."""
    cache = {}

    def get(model: str):
        if model not in cache:
            cache[model] = run_sumo(
                model, SEED, RATE, DURATION_S, DRAIN_S, work_dir=tmp_path_factory.mktemp(model), keep_trace=True
            )
        return cache[model]

    return get


def test_missing_sumo_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "sumo", None)  # import sumo now raises ImportError
    with pytest.raises(SumoMissing, match=r"pip install -e '\.\[sumo\]'"):
        sumo_home()
    assert not sumo_available()


def test_larger_junction_keeps_both_arcs_tangent_and_on_the_junction_edge():
    p = geometry_params(5.5)
    assert (p.left_turn_radius_m, p.right_turn_radius_m) == (7.0, 4.0)
    for path in rowsim_paths(p).values():
        x, y, _ = path.pose_at(path.s_exit)
        assert max(abs(x), abs(y)) == pytest.approx(5.5)
        assert min(abs(x), abs(y)) == pytest.approx(1.5)
    assert geometry_params(3.0) == ModelParams()


@pytest.mark.parametrize("half", [3.0, 5.5])
def test_turn_polylines_are_as_long_as_rowsim_arcs(half):
    for path in rowsim_paths(geometry_params(half)).values():
        pts = connection_shape(path)
        length = sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))
        assert length == pytest.approx(path.junction_length, abs=1e-9)
        assert pts[0] == pytest.approx(path.pose_at(path.s_entry)[:2], abs=1e-12)
        assert pts[-1] == pytest.approx(path.pose_at(path.s_exit)[:2], abs=1e-12)
        if path.movement != "S":  # every point within 2 mm of the circle
            r = path.params.left_turn_radius_m if path.movement == "L" else path.params.right_turn_radius_m
            corner = (math.copysign(half, pts[0][0] + pts[-1][0]), math.copysign(half, pts[0][1] + pts[-1][1]))
            for q in pts:
                assert abs(math.dist(q, corner) - r) < 2e-3


@needs_sumo
@pytest.mark.parametrize("half", [3.0, 5.5])
def test_network_has_the_spec_geometry(tmp_path, half):
    params = geometry_params(half)
    world = World(params)
    net = build_network(tmp_path, "allway_stop", params)
    stop_lines = {1: (-1.5, half), 3: (half, 1.5), 5: (1.5, -half), 7: (-half, -1.5)}
    for lane, (x, y) in stop_lines.items():
        shape = net.lane_shapes[f"in{lane}_0"]
        assert shape[-1] == pytest.approx((x, y), abs=1e-6)  # the stop line at the junction edge
        assert net.lane_lengths[f"in{lane}_0"] == pytest.approx(world.path(lane, "S").s_entry + 3.5, abs=1e-6)
    exits = {2: (1.5, 100.0), 4: (100.0, -1.5), 6: (-1.5, -100.0), 8: (-100.0, 1.5)}
    for lane, (x, y) in exits.items():
        shape = net.lane_shapes[f"out{lane}_0"]
        assert shape[-1] == pytest.approx((x, y), abs=1e-6)  # rowsim's exit point
        assert max(abs(c) for c in shape[0]) == pytest.approx(half, abs=1e-6)
    for (lane, mv), m in net.lane_maps.items():
        path = world.path(lane, mv)
        internal = [k for k in m if k.startswith(":")]
        assert sum(net.lane_lengths[k] for k in internal) == pytest.approx(path.junction_length, abs=1e-6)
        assert all(abs(m[k].scale - 1) < 1e-6 for k in m)
        assert m[f"out{path.lane_out}_0"].base_m == pytest.approx(path.s_exit)
    for model in JUNCTION_TYPES:  # each junction type is what netconvert built (read_network checks)
        built = build_network(tmp_path / model, model, params)
        assert read_network(built.net_file, model, params, 3.5).junction_type == model


@needs_sumo
def test_sumo_gets_exactly_rowsims_arrivals(runs):
    run = runs("allway_stop")
    expected = generate(SEED, RATE, DURATION_S)
    routes = read_routes(run.work_dir / "demand.rou.xml")
    assert [(a.vehicle_id, a.lane_in, a.movement) for a in expected] == [r[:3] for r in routes]
    assert [r[3] for r in routes] == pytest.approx([a.arrival_s for a in expected], abs=5e-4)
    trips = read_tripinfo(run.work_dir / "tripinfo.xml")
    assert sorted(trips) == [a.vehicle_id for a in expected]
    rows = {r.vehicle_id: r for r in run.vehicles}
    for a in expected:
        r = rows[a.vehicle_id]
        assert (r.lane_in, r.movement, r.arrival_s) == (a.lane_in, a.movement, a.arrival_s)
        assert r.insert_s is not None and r.insert_s >= a.arrival_s - 5e-4  # inserted at or after arrival
    # the first vehicle of every lane finds an empty lane: inserted at the next step
    for lane in (1, 3, 5, 7):
        first = next(a for a in expected if a.lane_in == lane)
        assert rows[first.vehicle_id].insert_s - first.arrival_s < 0.1 + 1e-9


@needs_sumo
def test_delays_by_rowsims_definition(runs):
    run = runs("priority")
    world = World(ModelParams())
    trips = read_tripinfo(run.work_dir / "tripinfo.xml")
    last_seen = {}
    for r in run.trace:
        last_seen[r.vehicle_id] = r.t_s
    for r in run.vehicles:
        path = world.path(r.lane_in, r.movement)
        assert (r.path_length_m, r.free_flow_s) == (path.length, path.free_flow_s)
        assert r.exit_s is not None
        assert r.delay_s == pytest.approx((r.exit_s - r.arrival_s) - path.length / path.speed_limit_mps)
        assert r.delay_s > -0.05  # nobody beats free flow (exit interpolated inside a 0.1 s step)
        # the exit lies after the vehicle's last tick and within SUMO's arrival step (+ its 0.1 m slack)
        assert last_seen[r.vehicle_id] < r.exit_s <= trips[r.vehicle_id].arrival_s + 0.1 / 5.0 + 1e-9
        assert r.insert_s <= r.enter_junction_s <= r.exit_s
    summary = run.summary()
    assert summary["generated"] == len(run.vehicles) and summary["drained"]


@needs_sumo
@pytest.mark.parametrize("model", JUNCTION_TYPES)
def test_short_run_of_each_junction_model(runs, model, tmp_path):
    run = runs(model)
    assert len(run.vehicles) == len(generate(SEED, RATE, DURATION_S)) > 0
    assert run.drained and run.end_s < DURATION_S + DRAIN_S
    assert all(r.exit_s is not None for r in run.vehicles)
    assert run.max_mapping_error_m < 5e-3  # SUMO drives rowsim's centrelines
    # kinematics are within rowsim's bounds; only footprint overlaps are SUMO's to answer for
    assert set(run.safety["violations"]) <= {"collision"}, run.safety["first_violations"][:3]
    assert run.safety["ticks_checked"] > 0 and run.trace
    assert run.sumo_warnings["teleport"] == 0
    # every overlap the checker counted belongs to a distinct pair, classified
    assert bool(run.safety["violations"].get("collision")) == bool(run.overlap_pairs)
    write_outputs(tmp_path, run)
    header = (tmp_path / "trace.csv").read_text().splitlines()[0]
    assert header == "t_s,vehicle_id,x_m,y_m,heading_rad,speed_mps,accel_mps2"
    assert len((tmp_path / "vehicles.csv").read_text().splitlines()) == len(run.vehicles) + 1


@needs_sumo
def test_a_run_without_fcd_is_the_same_simulation_read_from_tripinfo(runs, tmp_path):
    """SUMO as a study runs it (``fcd=False``): no trace written or checked, the same trips."""
    with_fcd = runs("allway_stop")
    bare = run_sumo("allway_stop", SEED, RATE, DURATION_S, DRAIN_S, work_dir=tmp_path, fcd=False)
    assert not (tmp_path / "fcd.xml").exists() and (with_fcd.work_dir / "fcd.xml").exists()
    assert bare.safety["safe"] is None and bare.safety["ticks_checked"] == 0 and not bare.safe
    assert (bare.drained, bare.end_s) == (with_fcd.drained, with_fcd.end_s)
    trips = read_tripinfo(tmp_path / "tripinfo.xml")
    assert trips == read_tripinfo(with_fcd.work_dir / "tripinfo.xml")  # FCD does not change the dynamics
    for r, f in zip(bare.vehicles, with_fcd.vehicles, strict=True):
        assert (r.vehicle_id, r.insert_s, r.free_flow_s) == (f.vehicle_id, f.insert_s, f.free_flow_s)
        assert r.exit_s == trips[r.vehicle_id].arrival_s and r.enter_junction_s is None
        assert abs(r.exit_s - f.exit_s) <= 0.1 + 1e-9  # SUMO's arrival step against the interpolated exit
    with pytest.raises(ValueError, match="keep_trace"):
        run_sumo("allway_stop", SEED, RATE, DURATION_S, DRAIN_S, keep_trace=True, fcd=False)


def test_conflict_kinds_are_rowsims():
    a = lambda lane, mv: Arrival(0, lane, mv, 0.0)
    spec, big = geometry_params(3.0), geometry_params(5.5)
    assert conflict_kind(a(1, "L"), a(5, "L"), spec) == "cross"  # 4.5 m arcs cross twice
    assert conflict_kind(a(1, "L"), a(5, "L"), big) == "near"  # 7 m arcs pass 1.56 m apart
    assert is_opposing_left(a(3, "L"), a(7, "L")) and not is_opposing_left(a(1, "L"), a(3, "L"))
    assert conflict_kind(a(5, "S"), a(3, "R"), spec) == "merge"  # both end on lane 2
    assert conflict_kind(a(5, "S"), a(5, "L"), spec) == "same_lane"
    assert conflict_kind(a(5, "R"), a(1, "R"), spec) == "none"


def test_log_warnings_are_counted_by_kind():
    log = "\n".join(
        [
            "Warning: Vehicle '3'; junction collision with vehicle '5', lane=':C_2_0', gap=-1.00, time=4.00.",
            "Warning: Vehicle '7' performs emergency braking on lane 'in1_0' with decel=6.00, wished=2.00.",
            "Warning: Teleporting vehicle '9'; waited too long (jam), lane='in3_0', time=300.00.",
            "Warning: something else",
            "Loading done.",
        ]
    )
    assert count_log_warnings(log) == {
        "collision": 1,
        "emergency_braking": 1,
        "teleport": 1,
        "emergency_stop": 0,
        "other": 1,
        "error": 0,
    }


def test_the_end_time_is_read_from_sumos_log_whichever_way_its_sentence_ends():
    from rowsim.sumo.outputs import simulation_end_s

    # a run cut at its time limit ends the sentence with a full stop right after the number
    assert simulation_end_s("Simulation ended at time: 1800.000.\nReason: The final simulation step\n") == 1800.0
    assert simulation_end_s("Simulation ended at time: 1234.50\n") == 1234.5
    assert simulation_end_s("no such line") is None
