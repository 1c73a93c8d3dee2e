"""Cold steps: a profile's `execute_cold` costs an action whose step starts after the robot idled
(`vlatime.profile.schema.COLD_IDLE_MS`); a profile without it runs as before, to the bit."""

from __future__ import annotations

import math
import re
from unittest import mock

import numpy as np
import pytest
import simpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from random_runs import assert_same_run, pipeline_params, profiles

from conftest import constant_profile
from vlatime.errors import VlatimeError
from vlatime.profile.distributions import Constant
from vlatime.profile.schema import STAGES
from vlatime.simulate import robot as robot_module
from vlatime.simulate import streams
from vlatime.simulate.engine import Engine
from vlatime.simulate.robot import Action, Robot
from vlatime.simulate.run import simulate
from vlatime.timeline.events import EXECUTE, EventLog


def _cold(prof, cold_ms):
    return prof.model_copy(
        update={"stages": prof.stages.model_copy(update={"execute_cold": Constant(value_ms=cold_ms)})}
    )


def _executes(log) -> np.ndarray:
    a = log.arrays()
    m = a["stage"] == EXECUTE
    return a["end"][m] - a["start"][m]


def test_every_stream_but_execute_colds_is_the_one_it_was():
    # the layout before execute_cold: the same stages, reply_transport last
    old_tail = [
        s for s in STAGES if s not in streams._STREAM_ORDER and s not in ("reply_transport", "execute_cold", "send")
    ] + [*streams.EXTRA_STREAMS, "reply_transport"]
    old = np.random.SeedSequence(7).spawn(len(streams._STREAM_ORDER) + 1 + len(old_tail))
    before = dict(zip(streams._STREAM_ORDER, old)) | dict(zip(old_tail, old[len(streams._STREAM_ORDER) + 1 :]))
    decisions, now = streams.stream_seeds(7)
    assert decisions.spawn_key == old[len(streams._STREAM_ORDER)].spawn_key
    assert set(now) == set(before) | {"execute_cold", "send"}
    for name, seq in before.items():
        assert now[name].spawn_key == seq.spawn_key, name


def test_without_execute_cold_the_robot_keeps_its_hot_path():
    prof = constant_profile(40, 5, 10)
    assert Engine(prof, 10).robot.cold_draw is None
    assert Engine(prof, 10).robot.run().__name__ == "_run_measured"
    assert Engine(_cold(prof, 25), 10).robot.run().__name__ == "_run_general"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(prof=profiles(), case=pipeline_params(), seed=st.integers(0, 2**16), mode=st.sampled_from(["measured", "paced"]))
def test_a_cold_stage_that_never_applies_changes_no_run(prof, case, seed, mode):
    """The run of a profile without execute_cold (the hot path where it applies) is the run
    of the general loop with the cold hook set but never cold: every stream, span and metric."""
    name, params = case
    if mode == "paced" and prof.control_period_ms is None:
        mode = "measured"
    kw = dict(actions=120, seed=seed, params=params, execute=mode, engine="simpy", keep_log=True)
    with mock.patch.object(robot_module, "COLD_IDLE_MS", math.inf):
        try:
            plain = simulate(name, prof, **kw)
        except VlatimeError as e:  # a pipeline's rules that break on these latencies: the same for both
            with pytest.raises(VlatimeError, match=re.escape(str(e))):
                simulate(name, _cold(prof, 1e6), **kw)
            return
        inert = simulate(name, _cold(prof, 1e6), **kw)
    assert_same_run(plain, inert, keep_log=True)


def test_sync_pays_the_cold_step_on_the_first_action_after_each_halt():
    # sync halts for every chunk: its first action follows the idle robot, the rest run back to back
    r = simulate("sync", _cold(constant_profile(40, 5, 10), 25), actions=40, params={"h": 5}, keep_log=True)
    e = _executes(r.log)
    assert r.engine == "simpy"
    assert np.allclose(e[::5], 25.0) and np.allclose(np.delete(e, np.s_[::5]), 10.0)
    warm = simulate("sync", constant_profile(40, 5, 10), actions=40, params={"h": 5}).metrics
    assert r.metrics.T_action_ms == pytest.approx(warm.T_action_ms + 15.0 / 5)


def test_a_robot_that_never_idles_steps_warm_after_its_first():
    # observing early, the next chunk comes before the last runs out: the queue is never empty
    p = {"h": 10, "N_eo": 3}
    r = simulate("afm+neo", _cold(constant_profile(5, 0.1, 10), 25), actions=60, params=p, keep_log=True)
    e = _executes(r.log)
    assert e[0] == pytest.approx(25.0) and np.allclose(e[1:], 10.0)


def test_on_a_period_grid_an_action_lasts_the_period_cold_or_not():
    prof = constant_profile(40, 5, 10).model_copy(update={"control_period_ms": 20.0})
    a = simulate("sync", prof, actions=40, params={"h": 5}, execute="period").metrics
    b = simulate("sync", _cold(prof, 25), actions=40, params={"h": 5}, execute="period").metrics
    assert a == b


def test_a_paced_robot_steps_cold_after_sleeping_out_its_period():
    # warm 10 ms leaves 10 of the 20 ms period asleep: the next step is cold (25 ms, an overrun),
    # after which the next starts at once, warm
    env = simpy.Environment()
    robot = Robot(env, EventLog(), None, 6, mode="paced", period_ms=20.0, draw=lambda: 10.0)
    robot.cold_draw = lambda: 25.0
    robot.extend(Action(k, 0.0, 0.0) for k in range(6))
    env.process(robot.run())
    env.run(until=robot.done)
    assert _executes(robot.log).tolist() == pytest.approx([20.0, 25.0, 20.0, 25.0, 20.0, 25.0])


def test_a_step_after_an_idle_gap_below_the_threshold_is_warm():
    env = simpy.Environment()
    robot = Robot(env, EventLog(), None, 3, draw=lambda: 10.0)
    robot.cold_draw = lambda: 25.0
    gap = robot.cold_idle_ms / 2
    robot.extend([Action(0, gap, 0.0), Action(1, gap + 10.0 + gap, 0.0), Action(2, 100.0, 0.0)])
    env.process(robot.run())
    env.run(until=robot.done)
    assert _executes(robot.log).tolist() == pytest.approx([10.0, 10.0, 25.0])


def test_a_profile_with_cold_steps_runs_on_simpy_without_a_closed_form():
    prof = _cold(constant_profile(40, 5, 10, 2), 25)
    r = simulate("sync", prof, actions=50, params={"h": 5}, deterministic=True)
    assert r.engine == "simpy" and r.closed_form is None
    assert any("execute_cold" in n for n in r.notes)
    with pytest.raises(VlatimeError, match="execute_cold"):
        simulate("sync", prof, actions=50, params={"h": 5}, engine="vector")
