"""What an iteration of a batch lasts: measured curves, the two bounds asked for by name, the rest of observe."""

from __future__ import annotations

import numpy as np
import pytest

from vlatime.errors import VlatimeError
from vlatime.fleet.costs import BatchCost
from vlatime.profile.distributions import Constant, Normal
from vlatime.profile.schema import load_profile


def _curves(curves):
    base = load_profile()
    return base.model_copy(update={"stages": base.stages.model_copy(update={"batch": curves})})


def _c(v):
    return Constant(value_ms=v)


def test_measured_reads_the_profiles_curve():
    cost = BatchCost(_curves({"observe": {1: _c(58.0), 4: _c(100.0)}}), "measured")
    assert cost.draw("observe", 4) == 100.0
    assert cost.draw("observe", 2) == pytest.approx(58.0 + 42.0 / 3)


def test_measured_refuses_what_the_profile_cannot_cost():
    cost = BatchCost(load_profile(), "measured")
    with pytest.raises(VlatimeError, match="no batch curve"):
        cost.draw("observe", 2)


def test_serial_is_b_passes_and_flat_is_one():
    p = load_profile()
    assert BatchCost(p, "serial").draw("observe", 3) == pytest.approx(3 * 58.0)
    assert BatchCost(p, "flat").draw("observe", 3) == 58.0
    assert BatchCost(p, "flat").draw("expert_step_chunk", 5) == 18.0  # the chunk step falls back to the expert step


def test_an_unknown_way_is_refused():
    with pytest.raises(VlatimeError, match="--batch-cost"):
        BatchCost(load_profile(), "guess")


def test_the_rest_of_observe_is_observe_less_its_vision_share():
    p = _curves({"observe": {4: _c(100.0)}, "observe_vision": {4: _c(30.0)}})
    assert BatchCost(p, "measured").draw("observe_rest", 4) == pytest.approx(70.0)
    assert BatchCost(load_profile(), "flat").draw("observe_rest", 2) == pytest.approx(58.0 - 17.65)


def test_check_refuses_before_a_run_and_lets_batches_of_one_pass():
    cost = BatchCost(load_profile(), "measured")
    cost.check(["observe", "expert_step"], 1)
    with pytest.raises(VlatimeError, match="observe"):
        cost.check(["observe", "expert_step"], 2)


def test_check_names_the_largest_measured_batch():
    cost = BatchCost(_curves({"observe": {8: _c(90.0)}, "expert_step": {8: _c(30.0)}}), "measured")
    cost.check(["observe", "expert_step"], 8)
    with pytest.raises(VlatimeError, match="up to 8"):
        cost.check(["observe", "expert_step"], 16)


def test_draws_follow_the_distribution_on_a_stream_of_the_seed():
    p = _curves({"expert_step": {4: Normal(mean_ms=40.0, std_ms=4.0)}})
    a = [BatchCost(p, "measured", seed=1).draw("expert_step", 4) for _ in range(1)]
    one = BatchCost(p, "measured", seed=1)
    xs = np.array([one.draw("expert_step", 4) for _ in range(4000)])
    assert xs[0] == a[0]
    assert xs.mean() == pytest.approx(40.0, rel=0.01) and xs.std() == pytest.approx(4.0, rel=0.05)
    other = BatchCost(p, "measured", seed=2)
    assert other.draw("expert_step", 4) != xs[0]


def test_each_size_has_its_own_stream():
    p = _curves({"expert_step": {2: Normal(mean_ms=20.0, std_ms=2.0), 3: Normal(mean_ms=20.0, std_ms=2.0)}})
    cost = BatchCost(p, "measured")
    assert cost.draw("expert_step", 2) != cost.draw("expert_step", 3)
