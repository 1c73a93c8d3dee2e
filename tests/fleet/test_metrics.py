"""What a fleet run measures: deadline misses, queueing, shares, the fleet's means and worst robot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import constant_profile
from vlatime.fleet.metrics import deadline_misses, mean_p95
from vlatime.fleet.run import plan_fleet, simulate_fleet
from vlatime.fleet.schedulers import parse_batching
from vlatime.fleet.spec import parse_groups
from vlatime.profile.schema import load_profile


@pytest.mark.parametrize(
    "starts,misses",
    [
        ([0.0, 50.0, 100.0, 150.0], 0),
        ([0.0, 100.0], 1),
        ([0.0, 125.0], 2),
        ([0.0, 30.0, 60.0], 0),
        ([0.0, 50.0 + 1e-12], 0),
        ([0.0], 0),
        ([], 0),
    ],
)
def test_deadline_misses_are_ticks_without_a_new_action(starts, misses):
    assert deadline_misses(np.array(starts), 50.0) == misses


def test_mean_and_p95_of_nothing_are_zero():
    assert mean_p95(np.array([])) == {"mean": 0.0, "p95": 0.0}
    assert mean_p95(np.array([1.0, 3.0])) == {"mean": 2.0, "p95": pytest.approx(2.9)}


def _run(pipeline, n, policy="fifo", profile=None, stagger=0.0, deterministic=True, actions=300, cost="measured"):
    prof = profile or load_profile()
    plans = plan_fleet(parse_groups(pipeline), n, prof, 20.0, "measured", stagger, {}, 0)
    return simulate_fleet(plans, prof, parse_batching(policy), actions, 0, deterministic, cost, stagger)


def test_a_robot_alone_never_waits_for_the_accelerator():
    r = _run("sync", 1).robots[0]
    assert r.queue_ms == {"mean": 0.0, "p95": 0.0} and r.passes > 0


def test_two_sync_robots_started_together_wait_for_each_other():
    run = _run("sync", 2)
    assert run.queue_ms["mean"] > 0 and run.utilisation == pytest.approx(1.0)


def test_sync_misses_a_deadline_at_every_halt_longer_than_a_period():
    # alone: observe 58 + 10 x 18 = 238 ms halts every 5 actions of 27 ms; at 20 Hz that is
    # ceil((238 + 27) / 50) - 1 = 5 missed ticks per cycle: 100 per 100 actions
    r = _run("sync", 1).robots[0]
    assert r.deadline_misses_per_100_actions == pytest.approx(100.0, abs=2.0)


def test_shares_add_up_to_the_busy_time_of_one_lane():
    run = _run("afm", 3, actions=200)
    shares = sum(r.metrics.accelerator_utilisation * r.metrics.wall_ms for r in run.robots)
    assert shares == pytest.approx(run.utilisation * run.wall_ms, rel=0.05)  # each share stops at its own robot's end


def test_the_fleet_row_averages_robots_and_keeps_the_worst():
    run = _run("sync,afm", 2)
    row, per = run.row(), [r.row() for r in run.robots]
    assert row["T_action_ms"] == pytest.approx(np.mean([p["T_action_ms"] for p in per]))
    assert row["worst.T_halt_ms"] == max(p["T_halt_ms"] for p in per)
    assert row["robots"] == 2 and row["batching"] == "fifo"


def test_the_mean_batch_is_one_under_fifo_and_more_when_batching():
    assert _run("sync", 3).batch_mean == 1.0
    assert _run("sync", 3, "continuous", cost="flat").batch_mean > 1.5


def test_a_closed_form_lands_in_the_row_and_none_is_nan():
    row = _run("sync", 2, profile=constant_profile(observe=10.0, step=9.0, execute=11.0), stagger=100.0).row()
    assert row["closed_form.T_action_ms"] == pytest.approx(40.0)
    assert math.isnan(_run("sync", 2, "continuous", cost="flat").row()["closed_form.T_action_ms"])


def test_batching_helps_a_saturated_server_when_batches_cost_less_than_their_members():
    fifo, cont = _run("sync", 4), _run("sync", 4, "continuous", cost="flat")
    assert cont.row()["T_action_ms"] < fifo.row()["T_action_ms"]


def test_batching_that_saves_nothing_does_not_help():
    fifo, serial = _run("sync", 4), _run("sync", 4, "continuous", cost="serial")
    assert serial.row()["T_action_ms"] >= fifo.row()["T_action_ms"] * 0.999
