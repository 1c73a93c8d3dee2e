"""Batch curves on a profile: what the schema accepts, and `batch_cost` between, at and past the sizes measured."""

from __future__ import annotations

import json

import pytest

from vlatime.errors import VlatimeError
from vlatime.profile.distributions import Constant, LogNormal, Normal
from vlatime.profile.schema import MAX_BATCH, load_profile, parse_profile


def _with_curves(curves: dict, **stages):
    base = load_profile()
    st = base.stages.model_copy(update={"batch": curves, **stages})
    return base.model_copy(update={"stages": st})


def _c(v):
    return Constant(value_ms=v)


def test_a_profile_without_curves_costs_a_batch_of_one_as_the_stage():
    p = load_profile()
    assert p.batch_cost("observe", 1) == p.stages.observe
    assert p.batch_cost("expert_step_chunk", 1) == p.stages.chunk_step()


def test_a_profile_without_curves_refuses_a_batch_of_two():
    with pytest.raises(VlatimeError, match="no batch curve for observe.*--batch-cost serial\\|flat"):
        load_profile().batch_cost("observe", 2)


def test_a_measured_size_is_the_measured_distribution():
    d = Normal(mean_ms=90.0, std_ms=3.0)
    p = _with_curves({"observe": {1: _c(58.0), 4: d}})
    assert p.batch_cost("observe", 4) == d
    assert p.batch_cost("observe", 1) == _c(58.0)


def test_between_measured_sizes_the_mean_is_on_the_line():
    p = _with_curves({"expert_step": {1: _c(18.0), 2: _c(20.0), 8: _c(32.0)}})
    assert p.batch_cost("expert_step", 5).mean() == pytest.approx(26.0)
    assert p.batch_cost("expert_step", 3).mean() == pytest.approx(22.0)


def test_between_measured_sizes_the_shape_is_the_one_below():
    low = LogNormal(median_ms=10.0, sigma=0.2)
    p = _with_curves({"observe": {2: low, 4: LogNormal(median_ms=20.0, sigma=0.1)}})
    mid = p.batch_cost("observe", 3)
    assert isinstance(mid, LogNormal) and mid.sigma == 0.2
    assert mid.mean() == pytest.approx((low.mean() + p.batch_cost("observe", 4).mean()) / 2)


def test_the_stage_itself_anchors_a_curve_that_does_not_measure_one():
    p = _with_curves({"observe": {4: _c(100.0)}})  # the stage: 58 ms
    assert p.batch_cost("observe", 2).mean() == pytest.approx(58.0 + (100.0 - 58.0) / 3)


def test_a_batch_past_the_largest_measured_is_refused():
    p = _with_curves({"observe": {1: _c(58.0), 8: _c(120.0)}})
    with pytest.raises(VlatimeError, match="up to 8; a batch of 9 would be extrapolated.*continuous:8"):
        p.batch_cost("observe", 9)


def test_the_chunk_step_reads_the_expert_steps_curve_when_it_has_none():
    p = _with_curves({"expert_step": {1: _c(18.0), 4: _c(30.0)}})
    assert p.stages.expert_step_chunk is None
    assert p.batch_cost("expert_step_chunk", 4) == _c(30.0)


def test_the_chunk_step_of_its_own_needs_a_curve_of_its_own():
    p = _with_curves({"expert_step": {4: _c(30.0)}}, expert_step_chunk=_c(20.0))
    with pytest.raises(VlatimeError, match="no batch curve for expert_step_chunk"):
        p.batch_cost("expert_step_chunk", 2)


@pytest.mark.parametrize("B", [0, -1, 2.5, True, "2"])
def test_a_batch_size_is_a_whole_number(B):
    with pytest.raises(VlatimeError, match="whole number"):
        load_profile().batch_cost("observe", B)


def test_only_model_stages_have_batches():
    with pytest.raises(VlatimeError, match="no model stage"):
        load_profile().batch_cost("execute", 2)


def test_a_missing_stage_is_named():
    p = load_profile()
    p = p.model_copy(update={"stages": p.stages.model_copy(update={"guided_step": None})})
    with pytest.raises(VlatimeError, match="no guided_step stage"):
        p.batch_cost("guided_step", 1)


def _data(curves):
    d = json.loads(load_profile().to_json())
    d["stages"]["batch"] = curves
    return d


def test_curves_load_from_json_with_their_sizes_as_keys():
    p = parse_profile(
        _data({"observe": {"1": {"kind": "constant", "value_ms": 58}, "4": {"kind": "constant", "value_ms": 90}}})
    )
    assert p.batch_cost("observe", 4).mean() == 90.0
    again = parse_profile(json.loads(p.to_json()))
    assert again == p


@pytest.mark.parametrize(
    "curves,needle",
    [
        ({"execute": {"2": {"kind": "constant", "value_ms": 1}}}, "stages.batch"),
        ({"observe": {"0": {"kind": "constant", "value_ms": 1}}}, "stages.batch.observe"),
        ({"observe": {str(MAX_BATCH + 1): {"kind": "constant", "value_ms": 1}}}, "stages.batch.observe"),
        ({"observe": {"two": {"kind": "constant", "value_ms": 1}}}, "stages.batch.observe"),
        ({"observe": {"2": {"kind": "constant", "value_ms": -1}}}, "stages.batch.observe"),
    ],
)
def test_bad_curves_are_one_line_errors_naming_the_field(curves, needle):
    with pytest.raises(VlatimeError, match=needle):
        parse_profile(_data(curves), "p.json")


def test_a_profile_without_curves_is_written_as_before():
    assert '"batch"' not in load_profile().to_json()


def test_deterministic_makes_every_curve_constant_at_its_mean():
    d = Normal(mean_ms=90.0, std_ms=3.0)
    p = _with_curves({"observe": {4: d}}).deterministic()
    assert p.stages.batch["observe"][4] == Constant(value_ms=d.mean())
