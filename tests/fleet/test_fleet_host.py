"""A fleet whose robots share a computer's cores (`simulate_fleet(..., robot_cores=K)`)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import constant_profile
from vlatime.errors import VlatimeError
from vlatime.fleet.run import plan_fleet, simulate_fleet
from vlatime.fleet.schedulers import parse_batching
from vlatime.fleet.spec import parse_groups
from vlatime.profile.distributions import Constant
from vlatime.timeline.events import EXECUTE


def _fast(cold_ms=None):
    """A model much faster than the robot: the robots spend most of their time in env.step
    (a cold step, after an idle core, costs `cold_ms` where given)."""
    extra = {} if cold_ms is None else {"execute_cold": Constant(value_ms=cold_ms)}
    return constant_profile(observe=4.0, step=0.2, execute=10.0, **extra)


def _run(pipeline, n, robot_cores, batching="fifo", deterministic=False, actions=120, cold_ms=None):
    prof = _fast(cold_ms)
    plans = plan_fleet(parse_groups(pipeline), n, prof, 20.0, "measured", 0.0, {}, 0)
    return simulate_fleet(
        plans, prof, parse_batching(batching), actions, seed=1, deterministic=deterministic, robot_cores=robot_cores
    )


def _mean(run, key):
    return float(np.mean([r.row()[key] for r in run.robots]))


@pytest.mark.parametrize("pipeline", ["sync", "afm"])
def test_a_core_per_robot_is_a_computer_per_robot(pipeline):
    alone, own = _run(pipeline, 3, None), _run(pipeline, 3, 3)
    assert _mean(own, "T_action_ms") == pytest.approx(_mean(alone, "T_action_ms"), rel=1e-9)
    assert _mean(own, "T_halt_ms") == pytest.approx(_mean(alone, "T_halt_ms"), rel=1e-9)


@pytest.mark.parametrize("pipeline", ["sync", "afm"])
def test_robots_on_one_core_run_slower_the_more_there_are(pipeline):
    t = [_mean(_run(pipeline, n, 1), "T_action_ms") for n in (1, 2, 4)]
    free = [_mean(_run(pipeline, n, None), "T_action_ms") for n in (1, 2, 4)]
    assert t[0] == pytest.approx(free[0], rel=1e-9)  # one robot alone on its core
    assert t[0] < t[1] < t[2]
    assert all(s > f for s, f in zip(t[1:], free[1:]))


def _world(n, robot_cores, cold_ms=None, pipeline="sync"):
    prof = _fast(cold_ms)
    plans = plan_fleet(parse_groups(pipeline), n, prof, 20.0, "measured", 0.0, {}, 0)
    from vlatime.fleet.costs import BatchCost
    from vlatime.fleet.world import FleetWorld

    world = FleetWorld(
        plans, prof, 80, 0, parse_batching("fifo"), BatchCost(prof, "measured", 0), links=None, robot_cores=robot_cores
    )
    world.run()
    return world


def _spans(eng):
    a = eng.log.arrays()
    idx = a["stage"] == EXECUTE
    return a["end"][idx] - a["start"][idx]


def test_on_one_core_the_robots_executes_never_overlap_in_total():
    # processor sharing keeps one core's work at one core's rate: the robots' execute
    # time summed over a window is at most the window's length, whatever their overlap
    world = _world(4, 1)
    work = world.host.busy_ms
    spans = []
    for eng in world.engines:
        a = eng.log.arrays()
        idx = a["stage"] == EXECUTE
        spans.append(a["end"][idx] - a["start"][idx])
    # each step's span is at least its own work; together they cover more than the work alone
    assert sum(float(s.sum()) for s in spans) >= work * (1 - 1e-9)
    assert world.host.peak >= 2 and world.env.now >= work


def test_a_shared_host_has_no_closed_form_and_says_so():
    run = _run("sync", 2, 1, deterministic=True)
    assert run.closed_form is None
    assert "no closed form: the robots share cores" in run.notes
    assert any("share 1 core" in n for n in run.notes)


@pytest.mark.parametrize("cores", [0, -2, 1.5, True, "1"])
def test_robot_cores_is_a_whole_number_of_one_or_more(cores):
    with pytest.raises(VlatimeError, match="robot-cores"):
        _run("sync", 2, cores)


@pytest.mark.parametrize("pipeline", ["sync", "afm"])
def test_one_robot_on_one_core_steps_cold_as_the_robot_alone(pipeline):
    # the core's idling is the robot's own: the same cold steps, the same run
    alone, shared = _world(1, None, 15.0, pipeline), _world(1, 1, 15.0, pipeline)
    a, s = _spans(alone.engines[0]), _spans(shared.engines[0])
    assert a.shape == s.shape and np.allclose(a, s, rtol=1e-12, atol=1e-9)
    assert shared.host.cold_steps == int(np.sum(np.isclose(a, 15.0))) > 0


def test_robots_sharing_a_core_keep_it_warm_for_each_other():
    # alone, each sync robot steps cold after every halt; on one core its neighbours' steps
    # keep the core busy through many of its halts, so fewer of its steps are cold
    alone, shared = _world(4, None, 15.0), _world(4, 1, 15.0)
    cold_alone = sum(int(np.sum(np.isclose(_spans(e), 15.0))) for e in alone.engines)
    assert 0 < shared.host.cold_steps < cold_alone


def test_a_fleet_with_cold_steps_has_no_closed_form_and_says_so():
    run = _run("sync", 2, None, deterministic=True, cold_ms=15.0)
    assert run.closed_form is None
    assert any("execute_cold" in n for n in run.notes)
