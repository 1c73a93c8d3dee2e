"""Robots on one clock: a fleet of one is the single-robot simulator, robots start when told, and run on past their count."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import constant_profile
from vlatime.fleet.costs import BatchCost
from vlatime.fleet.run import plan_fleet, simulate_fleet
from vlatime.fleet.schedulers import parse_batching
from vlatime.fleet.spec import parse_groups
from vlatime.fleet.world import FleetWorld
from vlatime.profile.schema import load_profile
from vlatime.simulate.pipelines import PIPELINES
from vlatime.simulate.run import simulate
from vlatime.timeline.events import EXECUTE

SMALL = "profiles/pi05-small-cpu.json"


def _alone(pipeline, profile, execute="measured", policy="fifo", actions=600, seed=3):
    plans = plan_fleet(parse_groups(pipeline), 1, profile, 20.0, execute, 0.0, {}, seed)
    return simulate_fleet(plans, profile, parse_batching(policy), actions, seed)


def _same(fleet_run, single):
    a, b = dataclasses.asdict(fleet_run.robots[0].metrics), dataclasses.asdict(single.metrics)
    util = a.pop("accelerator_utilisation"), b.pop("accelerator_utilisation")
    assert a == b
    assert fleet_run.utilisation == single.metrics.accelerator_utilisation
    assert util[0] == pytest.approx(util[1], rel=1e-12)  # a robot's share: its passes summed, not their union


@pytest.mark.parametrize("pipeline", list(PIPELINES))
@pytest.mark.parametrize("execute", ["measured", "period", "paced"])
def test_a_fleet_of_one_under_fifo_is_simulate_to_the_bit(pipeline, execute):
    prof = load_profile(SMALL)
    single = simulate(pipeline, prof, 600, 3, {"control_period_ms": 50.0}, execute=execute, engine="simpy")
    _same(_alone(pipeline, prof, execute), single)


@pytest.mark.parametrize("pipeline", ["sync", "afm", "afm+aeo", "rtc"])
@pytest.mark.parametrize("policy", ["static:1:0", "continuous"])
def test_a_fleet_of_one_batches_nothing_and_runs_as_alone(pipeline, policy):
    prof = load_profile(SMALL)
    single = simulate(pipeline, prof, 600, 3, {"control_period_ms": 50.0}, engine="simpy")
    _same(_alone(pipeline, prof, policy=policy), single)


def _world(pipeline, n, profile, stagger=0.0, policy="fifo", actions=200, execute="measured"):
    plans = plan_fleet(parse_groups(pipeline), n, profile, 20.0, execute, stagger, {}, 0)
    b = parse_batching(policy)
    w = FleetWorld(plans, profile, actions, 0, b, BatchCost(profile, "flat"))
    w.run()
    return w


def _starts(w, i):
    a = w.engines[i].log.arrays()
    return a["start"][a["stage"] == EXECUTE]


def test_robots_start_at_their_offsets():
    w = _world("sync", 3, load_profile(), stagger=1000.0)
    for i in range(3):
        assert _starts(w, i)[0] >= 1000.0 * i


def test_a_robot_on_the_control_grid_keeps_its_own_grid():
    prof = constant_profile(observe=10.0, step=1.0, execute=5.0)
    w = _world("sync", 2, prof, stagger=7.0, execute="period")
    ticks = (_starts(w, 1) - 7.0) / 50.0
    assert np.allclose(ticks, np.round(ticks))


def test_robots_that_finish_first_run_on_so_the_last_still_shares_the_server():
    w = _world("sync:1,afm:1", 2, load_profile(), actions=300)
    executed = [e.robot.executed for e in w.engines]
    assert min(executed) >= 300 and max(executed) > 300
    assert all(f is not None for f in w.finish)


def test_each_robot_runs_its_own_pipeline():
    run = simulate_fleet(
        plan_fleet(parse_groups("sync,afm"), 2, load_profile(), 20.0, "measured", 0.0, {}, 0),
        load_profile(),
        parse_batching("fifo"),
        300,
    )
    assert [r.plan.pipeline for r in run.robots] == ["sync", "afm"]
    assert run.robots[0].metrics.T_action_ms != run.robots[1].metrics.T_action_ms


def test_a_robot_started_later_alone_measures_as_one_started_at_once():
    prof = load_profile(SMALL)
    early = _world("afm", 1, prof)
    late = FleetWorld(
        [
            dataclasses.replace(p, offset_ms=250.0)
            for p in plan_fleet(parse_groups("afm"), 1, prof, 20.0, "measured", 0.0, {}, 0)
        ],
        prof,
        200,
        0,
        parse_batching("fifo"),
        BatchCost(prof, "flat"),
    )
    late.run()
    from vlatime.fleet.metrics import robot_metrics

    a, b = robot_metrics(early, 0).metrics, robot_metrics(late, 0).metrics
    assert a.T_action_ms == pytest.approx(b.T_action_ms, rel=1e-12)
    assert a.startup_ms == pytest.approx(b.startup_ms, rel=1e-9) and a.wall_ms == pytest.approx(b.wall_ms, rel=1e-9)


def test_the_same_seed_gives_the_same_fleet():
    a = _world("afm+aeo", 3, load_profile(SMALL), policy="continuous")
    b = _world("afm+aeo", 3, load_profile(SMALL), policy="continuous")
    assert [list(e.log.end) for e in a.engines] == [list(e.log.end) for e in b.engines]


def test_more_robots_do_not_change_what_the_first_draws_alone():
    prof = load_profile(SMALL)
    one = _world("sync", 1, prof, stagger=1e5, actions=50)
    two = _world("sync", 2, prof, stagger=1e5, actions=50)  # the second starts long after the first is done
    assert list(_starts(one, 0)) == list(_starts(two, 0)[:50])


def test_a_batch_the_profile_cannot_cost_is_refused_before_anything_runs():
    from vlatime.errors import VlatimeError

    plans = plan_fleet(parse_groups("sync"), 4, load_profile(), 20.0, "measured", 0.0, {}, 0)
    with pytest.raises(VlatimeError, match="no batch curve for observe, so a batch of 4"):
        simulate_fleet(plans, load_profile(), parse_batching("continuous"), 100)


def test_a_fleet_too_large_for_memory_is_refused():
    from vlatime.errors import VlatimeError

    plans = plan_fleet(parse_groups("sync"), 4, load_profile(), 20.0, "measured", 0.0, {}, 0)
    with pytest.raises(VlatimeError, match="more than a run can hold"):
        simulate_fleet(plans, load_profile(), parse_batching("fifo"), 6_000_000)
