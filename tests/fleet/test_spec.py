"""What a fleet is, parsed: sizes, pipeline groups and how they are dealt, starts, targets."""

from __future__ import annotations

import math

import pytest

from vlatime.errors import VlatimeError
from vlatime.fleet.spec import (
    MAX_ROBOTS,
    Group,
    check_hz,
    check_params,
    deal,
    offsets,
    parse_groups,
    parse_sizes,
    parse_stagger,
    parse_target,
)


@pytest.mark.parametrize(
    "text,sizes",
    [("4", [4]), ("1..4", [1, 2, 3, 4]), ("1,2,4,8", [1, 2, 4, 8]), (" 3 .. 5 ", [3, 4, 5]), ("16", [16])],
)
def test_sizes(text, sizes):
    assert parse_sizes(text) == sizes


@pytest.mark.parametrize(
    "text,needle",
    [
        ("0", "from 1 to"),
        ("-1", "not a whole number"),
        ("5..1", "empty range"),
        ("1,1", "repeats"),
        ("a", "not a whole number"),
        ("", "not a whole number"),
        ("2.5", "not a whole number"),
        (f"1..{MAX_ROBOTS + 1}", "from 1 to"),
        ("1..", "not a whole number"),
    ],
)
def test_bad_sizes_are_one_line_errors(text, needle):
    with pytest.raises(VlatimeError, match=needle):
        parse_sizes(text)


def test_groups_with_counts_and_rates():
    assert parse_groups("afm+aeo:4,sync:2@30") == [Group("afm+aeo", 4, None), Group("sync", 2, 30.0)]
    assert parse_groups("sync") == [Group("sync", 1, None)]
    assert parse_groups(" afm , sync@10 ") == [Group("afm", 1, None), Group("sync", 1, 10.0)]


@pytest.mark.parametrize(
    "text,needle",
    [
        ("nope", "unknown pipeline"),
        ("sync:0", "count"),
        ("sync:x", "count"),
        ("sync:99999", "count"),
        ("sync@0", "rate"),
        ("sync@nan", "rate"),
        ("sync@fast", "rate"),
        (",sync", "empty pipeline name"),
        ("sync,", "empty pipeline name"),
        (":3", "empty pipeline name"),
    ],
)
def test_bad_groups_are_one_line_errors(text, needle):
    with pytest.raises(VlatimeError, match=needle):
        parse_groups(text)


def test_groups_are_dealt_in_order_and_over_again():
    gs = parse_groups("afm+aeo:2,sync")
    assert [g.pipeline for g in deal(gs, 7)] == ["afm+aeo", "afm+aeo", "sync"] * 2 + ["afm+aeo"]
    assert [g.pipeline for g in deal(gs, 1)] == ["afm+aeo"]


def test_a_fleet_of_the_groups_total_is_the_mix_as_written():
    gs = parse_groups("afm+aeo:4,sync:2")
    dealt = [g.pipeline for g in deal(gs, 6)]
    assert dealt.count("afm+aeo") == 4 and dealt.count("sync") == 2


@pytest.mark.parametrize("value", [0, -1, math.nan, math.inf, 1e5, "x", None])
def test_bad_rates(value):
    with pytest.raises(VlatimeError, match="Hz"):
        check_hz(value)


def test_rates():
    assert check_hz(20) == 20.0 and check_hz("12.5") == 12.5


def test_stagger_is_a_spacing_or_random():
    assert parse_stagger("0") == 0.0
    assert parse_stagger(25) == 25.0
    assert parse_stagger("random") is None


@pytest.mark.parametrize("text", ["-1", "nan", "inf", "x", "1e9", ""])
def test_bad_staggers(text):
    with pytest.raises(VlatimeError, match="--stagger"):
        parse_stagger(text)


def test_fixed_offsets_are_i_times_the_spacing():
    assert offsets(10.0, [50.0] * 4, seed=0) == [0.0, 10.0, 20.0, 30.0]


def test_random_offsets_fall_in_each_robots_first_period_and_repeat_with_the_seed():
    a = offsets(None, [50.0, 50.0, 10.0, 10.0], seed=3)
    assert a == offsets(None, [50.0, 50.0, 10.0, 10.0], seed=3)
    assert a != offsets(None, [50.0, 50.0, 10.0, 10.0], seed=4)
    assert all(0 <= x < p for x, p in zip(a, [50.0, 50.0, 10.0, 10.0]))


def test_targets():
    t = parse_target("T_halt_ms<=50")
    assert (t.metric, t.op, t.bound) == ("T_halt_ms", "<=", 50.0) and str(t) == "T_halt_ms<=50"
    assert t.holds(50.0) and not t.holds(50.1) and not t.holds(math.nan)
    assert parse_target("accelerator_utilisation < 0.9").holds(0.5)
    assert parse_target("staleness_ms.p95>=1").holds(2)


@pytest.mark.parametrize(
    "text,needle",
    [
        ("T_halt_ms", "expected METRIC OP NUMBER"),
        ("T_halt_ms<=x", "not a number"),
        ("T_halt_ms<=inf", "finite"),
        ("bogus<=1", "unknown metric"),
        ("T_halt_ms=<1", "expected"),
        ("", "expected"),
    ],
)
def test_bad_targets(text, needle):
    with pytest.raises(VlatimeError, match=needle):
        parse_target(text)


def test_a_parameter_no_pipeline_of_the_fleet_has_is_refused():
    check_params(parse_groups("sync,afm"), {"h": 5, "chunk": 10})
    with pytest.raises(VlatimeError, match="'N_eo'"):
        check_params(parse_groups("sync,afm"), {"N_eo": 1})
