"""`fleet()`: sizes x policies x seeds, checked before the first run, and the capacity under targets."""

from __future__ import annotations

import pytest

from conftest import constant_profile
from vlatime.errors import VlatimeError
from vlatime.fleet import fleet


def _small(**kw):
    args = dict(pipeline="sync", robots="1..3", actions=200, deterministic=True)
    args.update(kw)
    return fleet(**args)


def test_one_run_per_policy_size_and_seed():
    s = _small(batching=["fifo", "continuous"], batch_cost="flat", seeds=2)
    assert len(s.runs) == 2 * 3 * 2
    assert [(r["batching"], r["robots"]) for r in s.summary()] == [
        (b, n) for b in ("fifo", "continuous") for n in (1, 2, 3)
    ]


def test_capacity_is_the_largest_fleet_where_every_robot_meets_the_target():
    s = _small(robots="1..4", targets=["T_action_ms<=100"])
    ta = {r["robots"]: r["worst.T_action_ms"] for r in s.summary()}
    assert s.capacity() == {"fifo": max(n for n, t in ta.items() if t <= 100)}


def test_no_fleet_meets_an_impossible_target():
    assert _small(targets=["T_halt_ms<=1"]).capacity() == {"fifo": None}


def test_no_targets_no_capacity():
    s = _small()
    assert s.capacity() == {} and all(r["meets"] is None for r in s.summary())


def test_a_fleet_target_reads_the_fleet():
    s = _small(robots="1,2", targets=["accelerator_utilisation<=0.9"])
    assert s.meets("fifo", 1) is True and s.meets("fifo", 2) is False


def test_several_targets_must_all_hold():
    s = _small(robots="1", targets=["T_action_ms<=100", "T_halt_ms<=10"])
    assert s.capacity() == {"fifo": None}


def test_seeds_give_bands():
    s = fleet("afm+aeo", robots="2", actions=300, seeds=3, profile="profiles/pi05-small-cpu.json")
    row = s.summary()[0]
    assert row["seeds"] == 3 and row["T_action_ms.p10"] <= row["T_action_ms"] <= row["T_action_ms.p90"]
    assert len({r.row()["T_action_ms"] for r in s.runs}) == 3


def test_the_rate_defaults_to_the_profiles_then_20_hz():
    assert fleet("sync", robots=1, actions=100).settings["control_hz"] == 20.0
    prof = constant_profile(observe=1.0, step=1.0, execute=1.0).model_copy(update={"control_period_ms": 100.0})
    assert fleet("sync", robots=1, actions=100, profile=prof).settings["control_hz"] == 10.0


def test_a_group_rate_overrides_the_default():
    s = fleet("sync@10,sync", robots=2, actions=100)
    assert [r.plan.control_hz for r in s.runs[0].robots] == [10.0, 20.0]


def test_parameters_reach_the_pipelines_that_have_them():
    s = fleet("sync,afm+neo", robots=2, actions=100, params={"h": 4})
    assert [r.plan.params.h for r in s.runs[0].robots] == [4, 4]


@pytest.mark.parametrize(
    "kw,needle",
    [
        ({"robots": "0"}, "from 1 to"),
        ({"pipeline": "nope"}, "unknown pipeline"),
        ({"batching": "lifo"}, "unknown --batching"),
        ({"stagger": "-3"}, "--stagger"),
        ({"targets": ["x<1"]}, "unknown metric"),
        ({"actions": 0}, "whole number >= 1"),
        ({"seeds": "0"}, "at least one seed"),
        ({"control_hz": 0}, "Hz"),
        ({"params": {"bogus": 1}}, "no pipeline of the fleet"),
        ({"params": {"h": 0}}, "invalid parameter h=0"),
        ({"execute": "fast"}, "execute must be one of"),
        ({"batching": "continuous"}, "no batch curve"),
        ({"batching": "continuous", "batch_cost": "guess"}, "--batch-cost"),
        ({"robots": "1..1000", "actions": 20_000_000}, "more than the 1e\\+10"),
    ],
)
def test_every_bad_argument_is_refused_before_anything_runs(kw, needle):
    with pytest.raises(VlatimeError, match=needle):
        _small(**kw)


def test_the_per_robot_table_has_a_row_per_robot_per_run():
    s = _small(robots="1,2")
    assert len(s.robot_rows()) == 3 and s.table().shape[0] == 3
