"""`vlatime validate --robots`: fleets of real clients, checked per robot and for the fleet.

The options and the prediction are checked without a model; one small real
fleet (pi05 tiny, two robots, continuous batching, through the network
emulator) runs end to end. Timings are not asserted: what must hold of any
real fleet is."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vlatime.errors import VlatimeError
from vlatime.profile.distributions import Constant
from vlatime.runtime import logs
from vlatime.validate.fleet import check_options, curve_sizes
from vlatime.validate.fleetcheck import FLEET_ROWS, FleetCheck, RobotCheck, batch_stats, predict, served_curves


@pytest.mark.parametrize(
    "robots,sizes", [([1], [1]), ([1, 2, 4], [1, 2, 4]), ([3], [1, 2, 3]), ([6], [1, 2, 4, 6]), ([2, 5], [1, 2, 4, 5])]
)
def test_a_fleet_is_profiled_at_powers_of_two_up_to_its_largest_size(robots, sizes):
    assert curve_sizes(robots) == sizes


@pytest.mark.parametrize(
    "robots,batching,network,needle",
    [
        ("0", "fifo", None, "--robots"),
        ("1,1", "fifo", None, "repeats"),
        ("2", "lifo", None, "unknown --batching"),
        ("2", "static:2", None, "static needs"),
        ("2", "fifo,fifo", None, "given twice"),
        ("2", "continuous", "nope", "nope"),
    ],
)
def test_bad_options_are_refused_before_anything_runs(robots, batching, network, needle):
    with pytest.raises(VlatimeError, match=needle):
        check_options(robots, batching, network)


def test_options_read_as_the_fleet_command_reads_them():
    sizes, policies, link = check_options("1..3", "fifo,static:2:5,continuous:4", "wifi6")
    assert sizes == [1, 2, 3] and policies == ["fifo", "static:2:5", "continuous:4"] and link.id == "wifi6"
    assert check_options([2], "continuous", "none")[2] is None


def _curved(make_profile, observe=10.0, step=2.0):
    """A constant profile with batch curves: observe and the chunk step at B = 1, 2, 4."""
    p = make_profile(observe, step, 5.0, expert_step_chunk=Constant(value_ms=step))
    batch = {
        "observe": {b: Constant(value_ms=observe * (0.5 + 0.5 * b)) for b in (1, 2, 4)},
        "expert_step_chunk": {b: Constant(value_ms=step * (0.9 + 0.1 * b)) for b in (1, 2, 4)},
    }
    return p.model_copy(update={"stages": p.stages.model_copy(update={"batch": batch}), "control_period_ms": 50.0})


def test_served_curves_move_with_how_much_slower_the_server_ran_each_stage(make_profile):
    base = _curved(make_profile)
    served = base.model_copy(
        update={"stages": base.stages.model_copy(update={"observe": Constant(value_ms=20.0)})}
    )  # observe ran twice as slow through the server; the chunk step as in process
    out = served_curves(served, base)
    assert out.stages.batch["observe"][4].mean() == pytest.approx(2 * base.stages.batch["observe"][4].mean())
    assert out.stages.batch["expert_step_chunk"][2].mean() == pytest.approx(
        base.stages.batch["expert_step_chunk"][2].mean()
    )
    assert out.stages.observe.mean() == 20.0


def test_the_prediction_is_the_fleet_simulator_with_the_real_starts(make_profile):
    prof = _curved(make_profile)
    runs = predict("sync", {}, prof, "continuous", [0.0, 7.5], 40, "measured", None, seeds=3)
    assert len(runs) == 3 and all(r.size == 2 for r in runs)
    assert [r.robots[1].plan.offset_ms for r in runs] == [7.5] * 3
    assert runs[0].batch_mean > 1.0  # two robots on one continuous server share iterations
    fifo = predict("sync", {}, prof, "fifo", [0.0, 7.5], 40, "measured", None, seeds=1)[0]
    assert fifo.batch_mean == 1.0
    linked = predict("sync", {}, prof, "fifo", [0.0, 7.5], 40, "measured", check_options("2", "fifo", "lte")[2], 1)
    assert linked[0].robots[0].metrics.T_halt_ms > fifo.robots[0].metrics.T_halt_ms  # LTE's uplink costs


def test_a_fleet_past_the_measured_batches_is_refused(make_profile):
    with pytest.raises(VlatimeError, match="up to 4"):
        predict("sync", {}, _curved(make_profile), "continuous", [0.0] * 5, 20, "measured", None, seeds=1)


def test_the_fleets_rows_are_its_robots_means(make_profile):
    from vlatime.simulate.run import simulate

    prof = _curved(make_profile)
    m = [simulate("sync", prof, 40, s).metrics for s in range(4)]
    checks = [RobotCheck(0, "a", 0.0, m[0], m[0], [m[0], m[1]]), RobotCheck(1, "b", 1.0, m[1], m[2], [m[2], m[3]])]
    f = FleetCheck("sync, continuous, 2 robots", "sync", "continuous", None, checks)
    rows = f.rows()
    assert len(rows) == 3 * len(FLEET_ROWS)
    fleet = {r["metric"]: r for r in rows if r["robot"] is None}
    t = fleet["T_action_ms"]
    assert t["measured"] == pytest.approx((m[0].T_action_ms + m[1].T_action_ms) / 2)
    assert t["replay"] == pytest.approx((m[0].T_action_ms + m[2].T_action_ms) / 2)
    per_seed = [(m[0].T_action_ms + m[2].T_action_ms) / 2, (m[1].T_action_ms + m[3].T_action_ms) / 2]
    assert t["predicted"] == pytest.approx(sum(per_seed) / 2) and t["predicted_min"] == pytest.approx(min(per_seed))
    assert set(f.meets("replay")) == {"T_action_ms", "T_halt_ms"}
    assert "at_robot_speed" not in t  # only where the robots' speed was taken into account
    for c, retimed in zip(checks, (m[3], m[0])):
        c.at_robot_speed = [retimed]
    t = {r["metric"]: r for r in f.rows() if r["robot"] is None}["T_action_ms"]
    assert t["at_robot_speed"] == pytest.approx((m[3].T_action_ms + m[0].T_action_ms) / 2)


def test_batch_stats_read_the_server_log(tmp_path):
    from vlatime.runtime.logs import LogFile

    log = LogFile(tmp_path / "server.jsonl")
    for t0, size, kind in ((100, 2, "observe"), (200, 1, "observe"), (300, 3, "expert_step"), (5000, 4, "observe")):
        log.write({"kind": "batch", "pass": kind, "size": size, "t0_ns": t0, "t1_ns": t0 + 50, "members": []})
    for t0, t1 in ((100, 150), (100, 150), (140, 200), (300, 350)):  # two members of one batch, then overlaps
        log.span("observe", t0, t1, obs=1)
    log.close()
    stats = batch_stats(tmp_path / "server.jsonl", 0, 1000)
    assert stats["observe"] == {"iterations": 2, "mean_size": 1.5, "largest": 2, "busy_share": 0.1}
    assert stats["expert_step"]["largest"] == 3
    assert stats["lane_busy"] == pytest.approx(0.15)  # 100..200 and 300..350


# -- one real fleet -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    pytest.importorskip("torch")
    pytest.importorskip("robosuite")
    from vlatime.commands.validate import validate_fleet

    out = tmp_path_factory.mktemp("fleet")
    v = validate_fleet(
        "sync", "2", "continuous", "wifi6", model="pi05", preset="tiny", actions=16, out=str(out), seeds=2
    )
    return v, out


@pytest.mark.torch
@pytest.mark.robosuite
def test_every_robot_ran_and_was_checked(fleet):
    v, _ = fleet
    assert v.failures == {}
    (f,) = v.fleets
    assert (f.pipeline, f.batching, f.robots, f.network) == ("sync", "continuous", 2, "wifi6")
    for c in f.checks:
        assert c.measured.actions == 16 and c.replay.actions == 16 and len(c.predicted) == 2
        executed = [r["action"] for r in logs.read(c.log) if r.get("kind") == "span" and r.get("stage") == "execute"]
        assert executed == list(range(16))
    assert max(c.start_ms for c in f.checks) < 1000.0  # started together, at the word
    assert "observe" in f.batches and "expert_step_chunk" in f.batches


@pytest.mark.torch
@pytest.mark.robosuite
def test_every_frame_crossed_the_emulator_and_the_server_logged_its_batches(fleet):
    v, out = fleet
    folder = Path(v.fleets[0].checks[0].log).parents[1]  # runs/<pipeline>/continuous/x2
    assert folder.name == "x2" and folder.parent.name == "continuous"
    frames = [r for r in logs.read(logs.stored(folder / "netem.jsonl")) if r.get("kind") == "frame"]
    assert {f["conn"] for f in frames} == {0, 1} and {f["dir"] for f in frames} == {"up", "down"}
    up = [f for f in frames if f["dir"] == "up" and f["bytes"] > 100_000]  # observations: two 224 x 224 images
    assert up and all(f["delay_ms"] > 4.0 for f in up)  # 301 kB over 582 Mbit/s is 4.1 ms before any latency
    server = logs.stored(out / "runs" / "continuous" / "server.jsonl")
    batches = [r for r in logs.read(server) if r.get("kind") == "batch"]
    assert batches and all(len(r["members"]) == r["size"] for r in batches)


@pytest.mark.torch
@pytest.mark.robosuite
def test_the_report_folder_and_a_rerun_reuses_the_runs(fleet, tmp_path):
    v, out = fleet
    assert {"index.md", "index.html", "fidelity.csv", "fleet.json"} <= set(v.files)
    summary = json.loads((out / "fleet.json").read_text())
    (label,) = summary["fleets"]
    assert summary["fleets"][label]["robots"] == 2 and summary["network"] == "wifi6"
    trace = json.loads((out / Path(next(f for f in v.files if f.endswith("trace.json")))).read_text())
    pids = {e["pid"] for e in trace["traceEvents"]}
    assert {1, 10, 11} <= pids  # the accelerator's batches, robot 0, robot 1
    named = {(e["pid"], e["args"]["name"]) for e in trace["traceEvents"] if e.get("name") == "process_name"}
    assert {(10, "robot 0"), (11, "robot 1")} <= named
    batches = [e for e in trace["traceEvents"] if e["pid"] == 1 and e.get("ph") == "X"]
    assert batches and all(" x" in e["name"] for e in batches)  # "<pass> x<size>"
    log = Path(v.fleets[0].checks[0].log)
    before = log.stat().st_mtime_ns
    from vlatime.commands.validate import validate_fleet

    again = validate_fleet(
        "sync", "2", "continuous", "wifi6", model="pi05", preset="tiny", actions=16, out=str(out), seeds=2
    )
    assert Path(again.fleets[0].checks[0].log).stat().st_mtime_ns == before
