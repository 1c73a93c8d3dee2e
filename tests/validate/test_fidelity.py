"""`fidelity`: errors, and a run's model stages against its profile's speed."""

from __future__ import annotations

import math

import pytest

from vlatime.profile.distributions import Constant
from vlatime.profile.schema import load_profile
from vlatime.validate.fidelity import at_run_speed, error, stage_drift


def test_error_is_relative_to_the_measurement():
    assert error(110.0, 100.0) == pytest.approx(0.10)
    assert error(90.0, 100.0) == pytest.approx(-0.10)
    assert error(0.0, 0.0) == 0.0 and math.isinf(error(1.0, 0.0))


def _stages(**ms):
    p = load_profile()
    return p.stages.model_copy(update={k: Constant(value_ms=v) for k, v in ms.items()})


def test_drift_is_the_runs_mean_over_the_profiles_less_one():
    stages = _stages(observe=100.0, expert_step_chunk=10.0, predictor=5.0)
    d = stage_drift({"observe": [140.0, 160.0], "expert_step_chunk": [9.0, 9.0], "latency": [1.0]}, stages)
    assert d == pytest.approx({"observe": 0.5, "expert_step_chunk": -0.1})  # no stage of a profile: left out


def test_at_run_speed_scales_each_drifted_stage_and_keeps_the_rest():
    p = load_profile()
    timed = at_run_speed(p, {"observe": 0.5, "expert_step": -0.25})
    assert timed.stages.observe.mean() == pytest.approx(1.5 * p.stages.observe.mean())
    assert timed.stages.expert_step.mean() == pytest.approx(0.75 * p.stages.expert_step.mean())
    assert timed.stages.execute == p.stages.execute and p.stages.observe.mean() == pytest.approx(58.0)


def test_drift_skips_stages_the_run_or_the_profile_lacks():
    stages = _stages(observe=100.0).model_copy(update={"guided_step": None})
    assert stage_drift({"guided_step": [30.0], "observe": []}, stages) == {}


def test_execute_drift_is_set_against_the_runs_own_mix_of_cold_and_warm_steps(make_profile):
    from vlatime.profile.distributions import Constant
    from vlatime.validate.fidelity import at_run_speed, stage_drift

    prof = make_profile(observe=10.0, step=1.0, execute=10.0, execute_cold=Constant(value_ms=20.0))
    run = {"execute": [20.0, 10.0, 10.0, 10.0]}
    assert stage_drift(run, prof.stages, [float("inf"), 0.0, 0.0, 0.0])["execute"] == pytest.approx(0.0)
    assert stage_drift(run, prof.stages)["execute"] == pytest.approx(0.25)  # no gaps: the warm mean alone
    slow = stage_drift({"execute": [40.0, 20.0, 20.0, 20.0]}, prof.stages, [float("inf"), 0.0, 0.0, 0.0])
    assert slow["execute"] == pytest.approx(1.0)
    fast = at_run_speed(prof, slow).stages
    assert fast.execute.mean() == pytest.approx(20.0) and fast.execute_cold.mean() == pytest.approx(40.0)


def test_execute_drift_counts_the_sends_the_runs_actions_held(make_profile):
    from vlatime.profile.distributions import Constant
    from vlatime.validate.fidelity import at_run_speed, stage_drift

    prof = make_profile(observe=10.0, step=1.0, execute=10.0, send=Constant(value_ms=2.0))
    run = {"execute": [12.0, 10.0, 12.0, 10.0], "send": [2.0, 2.0, 2.0]}  # two sends inside actions, one in a halt
    d = stage_drift(run, prof.stages, sends_in_actions=2)
    assert d["execute"] == pytest.approx(0.0) and d["send"] == pytest.approx(0.0)
    assert stage_drift(run, prof.stages)["execute"] == pytest.approx(0.1)  # taken for steps alone
    assert at_run_speed(prof, d).stages.send.mean() == pytest.approx(2.0)


def _fid(t_action, halt_measured, halt_predicted):
    from vlatime.validate.fidelity import Fidelity, error

    rows = [
        {"metric": "T_action_ms", "measured": t_action, "predicted": t_action, "predicted_error": 0.0},
        {
            "metric": "T_halt_ms",
            "measured": halt_measured,
            "predicted": halt_predicted,
            "predicted_error": error(halt_predicted, halt_measured),
        },
    ]
    return Fidelity("p", rows, {})


def test_a_halt_negligible_on_both_sides_meets_its_target():
    from vlatime.validate.fidelity import NEGLIGIBLE_HALT

    small = NEGLIGIBLE_HALT * 14.0
    assert _fid(14.0, small / 3, 0.0).meets("predicted")["T_halt_ms"]  # -100%, of next to nothing
    assert not _fid(14.0, small / 3, 2 * small).meets("predicted")["T_halt_ms"]  # a halt the robot did not make
    assert not _fid(14.0, 2 * small, 0.0).meets("predicted")["T_halt_ms"]  # one it made
    assert (
        _fid(14.0, 10.0, 11.0).meets("predicted")["T_halt_ms"]
        and not _fid(14.0, 10.0, 12.0).meets("predicted")["T_halt_ms"]
    )
