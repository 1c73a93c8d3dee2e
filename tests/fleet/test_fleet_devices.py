"""The capacity question on what-if devices (`vlatime.fleet.devices`)."""

from __future__ import annotations

import pytest

from vlatime.errors import VlatimeError
from vlatime.fleet.devices import capped, curve_sizes, device_capacity, parse_devices
from vlatime.fleet.schedulers import parse_batching
from vlatime.fleet.study import fleet
from vlatime.whatif.batch import batch_curves
from vlatime.whatif.derive import whatif

TARGET = ["T_action_ms<=50"]


@pytest.mark.parametrize(
    "top, sizes", [(1, [1]), (2, [1, 2]), (5, [1, 2, 4, 5]), (8, [1, 2, 4, 8]), (12, [1, 2, 4, 8, 12])]
)
def test_the_curve_covers_powers_of_two_and_the_largest_fleet(top, sizes):
    assert curve_sizes(top) == sizes


@pytest.mark.parametrize(
    "spec, fits, robots, label",
    [
        ("fifo", 1, 8, "fifo"),
        ("continuous", 4, 8, "continuous:4"),
        ("continuous", 8, 8, "continuous"),
        ("continuous:2", 8, 16, "continuous:2"),
        ("continuous:8", 4, 16, "continuous:4"),
        ("continuous:8", 4, 4, "continuous:8"),
        ("static:8:5", 4, 8, "static:4:5"),
        ("static:2:5", 4, 8, "static:2:5"),
    ],
)
def test_a_policys_batch_is_capped_at_what_the_memory_holds(spec, fits, robots, label):
    assert capped(parse_batching(spec), fits, robots).label == label


@pytest.mark.parametrize("bad", ["", "a800,", ",l4", "a800,a800", ",".join(f"d{i}" for i in range(17))])
def test_device_lists_are_checked(bad):
    with pytest.raises(VlatimeError, match="--device"):
        parse_devices(bad)


def test_the_capacity_question_needs_a_target():
    with pytest.raises(VlatimeError, match="--target"):
        device_capacity("a800", "sync", "1,2", [])


def test_an_unknown_device_is_refused_before_any_fleet_runs():
    with pytest.raises(VlatimeError):
        device_capacity("a800,no-such-gpu", "sync", "1,2", TARGET, actions=50)


def test_each_device_runs_the_study_on_its_own_predicted_curves():
    caps = device_capacity("a800,l4", "afm", "1..3", TARGET, actions=200, batching="fifo,continuous")
    assert [c.device for c in caps] == ["a800", "l4"]
    for c in caps:
        w = whatif(None, device=c.device)
        prof = batch_curves(w, [1, 2, 3]).on(w.profile)
        direct = fleet("afm", "1..3", prof, batching=["fifo", "continuous"], targets=TARGET, actions=200)
        assert c.study.capacity() == direct.capacity()
        assert c.profile == prof.name and c.max_batch == 3
        rows = {r["batching"]: r for r in c.rows()}
        assert set(rows) == {"fifo", "continuous"}
        for b, r in rows.items():
            at = r["capacity"] or 1
            want = next(s for s in direct.summary() if s["batching"] == b and s["robots"] == at)
            assert r["T_action_ms"] == pytest.approx(want["T_action_ms"], rel=1e-12)


def test_a_device_the_policy_does_not_fit_is_listed_as_such():
    (c,) = device_capacity("orin-nano", "sync", "1,2", TARGET, actions=50)
    assert c.study is None and "does not fit" in c.why
    (row,) = c.rows()
    assert row["fits"] is False and row["capacity"] is None


def test_a_faster_device_keeps_at_least_as_many_robots():
    caps = {c.device: c for c in device_capacity("a800,l4", "sync", "1..4", TARGET, actions=200, batching="fifo")}
    a800, l4 = (caps[d].study.capacity()["fifo"] or 0 for d in ("a800", "l4"))
    assert a800 >= l4
