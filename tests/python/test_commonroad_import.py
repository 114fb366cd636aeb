"""islc's CommonRoad reader against the reference reader, commonroad-io (pinned in
.ci/requirements-python.txt), on the vendored scenarios of tests/fixtures/commonroad: the same
lanelets (bounds, successors, predecessors, adjacency), intersections (incoming lanelets and their
left, straight and right successors), planning problems (initial state, goal time intervals) and
dynamic obstacles, read both ways. islc's side is `islc import commonroad FILE --dump-json`.

commonroad-io reads a 2020a file into its newer model: an incoming's successorsLeft/Straight/Right
become outgoing_left/straight/right (the same lanelet ids), and it keeps no isLeftOf, which is
therefore not compared here (tests/import_commonroad.rs checks the order it gives).
"""

import json
import subprocess
import warnings

import numpy as np
import pytest
from commonroad.common.file_reader import CommonRoadFileReader

FILES = [
    "FRA_Anglet-1_1_T-1.xml",
    "test_reading_intersection_traffic_sign.xml",
    "ARG_Carcarana-4_5_T-1.xml",
]


def read_both(islc_bin, repo, name):
    path = repo / "tests" / "fixtures" / "commonroad" / name
    out = subprocess.run(
        [islc_bin, "import", "commonroad", str(path), "--dump-json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    ours = json.loads(out.stdout)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario, problems = CommonRoadFileReader(str(path)).open()
    return ours, scenario, problems


@pytest.mark.parametrize("name", FILES)
def test_lanelets_agree(islc_bin, repo, name):
    ours, scenario, _ = read_both(islc_bin, repo, name)
    net = scenario.lanelet_network
    assert sorted(int(k) for k in ours["lanelets"]) == sorted(l.lanelet_id for l in net.lanelets)
    for l in net.lanelets:
        o = ours["lanelets"][str(l.lanelet_id)]
        np.testing.assert_allclose(np.array(o["left"]), l.left_vertices, rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.array(o["right"]), l.right_vertices, rtol=0, atol=1e-9)
        assert sorted(o["successors"]) == sorted(l.successor), l.lanelet_id
        assert sorted(o["predecessors"]) == sorted(l.predecessor), l.lanelet_id
        for side, adj, same in [
            ("adjacent_left", l.adj_left, l.adj_left_same_direction),
            ("adjacent_right", l.adj_right, l.adj_right_same_direction),
        ]:
            if adj is None:
                assert o[side] is None, (l.lanelet_id, side)
            else:
                assert o[side] == [adj, bool(same)], (l.lanelet_id, side)
        assert sorted(o["traffic_signs"]) == sorted(l.traffic_signs), l.lanelet_id
        assert sorted(o["traffic_lights"]) == sorted(l.traffic_lights), l.lanelet_id


@pytest.mark.parametrize("name", FILES)
def test_intersections_agree(islc_bin, repo, name):
    ours, scenario, _ = read_both(islc_bin, repo, name)
    theirs = {i.intersection_id: i for i in scenario.lanelet_network.intersections}
    assert sorted(i["id"] for i in ours["intersections"]) == sorted(theirs)
    for i in ours["intersections"]:
        ref = {g.incoming_id: g for g in theirs[i["id"]].incomings}
        assert sorted(inc["id"] for inc in i["incomings"]) == sorted(ref)
        for inc in i["incomings"]:
            g = ref[inc["id"]]
            assert set(inc["lanelets"]) == set(g.incoming_lanelets)
            for turn, want in [("left", g.outgoing_left), ("straight", g.outgoing_straight), ("right", g.outgoing_right)]:
                got = {l for t, l in inc["successors"] if t == turn}
                assert got == set(want), (i["id"], inc["id"], turn)


@pytest.mark.parametrize("name", FILES)
def test_planning_problems_and_obstacles_agree(islc_bin, repo, name):
    ours, scenario, problems = read_both(islc_bin, repo, name)
    # commonroad-io rewrites an id that is not of the benchmark form ("ZAM_test_0-1" of the test
    # junction becomes "ZAM_ZAMtest01-1"); islc keeps it as written.
    if name != "test_reading_intersection_traffic_sign.xml":
        assert ours["benchmark_id"] == str(scenario.scenario_id)
    assert ours["time_step"] == pytest.approx(scenario.dt)
    theirs = problems.planning_problem_dict
    assert sorted(p["id"] for p in ours["planning_problems"]) == sorted(theirs)
    for p in ours["planning_problems"]:
        ref = theirs[p["id"]]
        np.testing.assert_allclose(p["position"], ref.initial_state.position, rtol=0, atol=1e-9)
        assert p["orientation"] == pytest.approx(ref.initial_state.orientation)
        assert p["velocity"] == pytest.approx(ref.initial_state.velocity)
        want = [(s.time_step.start, s.time_step.end) for s in ref.goal.state_list]
        assert [tuple(t) for t in p["goal_times"]] == want
    dynamic = sorted(o["id"] for o in ours["obstacles"] if o["dynamic"])
    assert dynamic == sorted(o.obstacle_id for o in scenario.dynamic_obstacles)


@pytest.mark.parametrize("vehicle_type", [1, 2, 3])
def test_vehicle_parameters_are_commonroads(islc_bin, repo, vehicle_type):
    """The bounds written for each vehicle type are those of commonroad-vehicle-models."""
    import importlib
    import math

    p = getattr(importlib.import_module(f"vehiclemodels.parameters_vehicle{vehicle_type}"), f"parameters_vehicle{vehicle_type}")()
    path = repo / "tests" / "fixtures" / "commonroad" / "FRA_Anglet-1_1_T-1.xml"
    out = subprocess.run(
        [islc_bin, "import", "commonroad", str(path), "--vehicle-type", str(vehicle_type)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert f"bicycle5d(wheelbase = {p.a + p.b:.3f} m, max_steer_rate = {p.steering.v_max:g} rad/s, max_accel = {p.longitudinal.a_max:g} m/s^2)" in text
    assert f"delta in [-{p.steering.max:g}, {p.steering.max:g}]" in text
    radius = math.ceil(math.hypot(p.b + p.l / 2, p.w / 2) * 100) / 100
    assert f"footprint radius {radius:g} m;" in text
