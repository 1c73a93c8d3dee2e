"""A fleet whose robots share a computer's cores (`simulate_fleet(..., robot_cores=K)`)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import constant_profile
from vlatime.errors import VlatimeError
from vlatime.fleet.run import plan_fleet, simulate_fleet
from vlatime.fleet.schedulers import parse_batching
from vlatime.fleet.spec import parse_groups
from vlatime.timeline.events import EXECUTE


def _fast():
    """A model much faster than the robot: the robots spend most of their time in env.step."""
    return constant_profile(observe=4.0, step=0.2, execute=10.0)


def _run(pipeline, n, robot_cores, batching="fifo", deterministic=False, actions=120):
    prof = _fast()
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


def test_on_one_core_the_robots_executes_never_overlap_in_total():
    # processor sharing keeps one core's work at one core's rate: the robots' execute
    # time summed over a window is at most the window's length, whatever their overlap
    prof = _fast()
    plans = plan_fleet(parse_groups("sync"), 4, prof, 20.0, "measured", 0.0, {}, 0)
    from vlatime.fleet.costs import BatchCost
    from vlatime.fleet.world import FleetWorld

    world = FleetWorld(
        plans, prof, 80, 0, parse_batching("fifo"), BatchCost(prof, "measured", 0), links=None, robot_cores=1
    )
    world.run()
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
