"""The robot's `send`: capturing an observation and sending its request is the control
thread's time, so it delays the robot's next step; a profile without it runs as before."""

from __future__ import annotations

import numpy as np
import pytest
import simpy

from conftest import constant_profile
from vlatime.errors import VlatimeError
from vlatime.profile.distributions import Constant
from vlatime.profile.schema import STAGES
from vlatime.simulate import streams
from vlatime.simulate.engine import Engine
from vlatime.simulate.robot import Action, Robot
from vlatime.simulate.run import simulate
from vlatime.timeline.events import EXECUTE, EventLog


def _with_send(prof, ms):
    return prof.model_copy(update={"stages": prof.stages.model_copy(update={"send": Constant(value_ms=ms)})})


def _ends(log) -> np.ndarray:
    a = log.arrays()
    return a["end"][a["stage"] == EXECUTE]


def _robot(n, execute=10.0):
    env = simpy.Environment()
    robot = Robot(env, EventLog(), None, n, draw=lambda: execute)
    robot.settle = True
    return env, robot


def test_every_stream_but_sends_is_the_one_it_was():
    # the layout before send: the same stages, reply_transport and execute_cold last
    late = ("reply_transport", "execute_cold")
    old_tail = [s for s in STAGES if s not in streams._STREAM_ORDER and s not in (*late, "send")]
    old_tail += [*streams.EXTRA_STREAMS, *late]
    old = np.random.SeedSequence(11).spawn(len(streams._STREAM_ORDER) + 1 + len(old_tail))
    before = dict(zip(streams._STREAM_ORDER, old)) | dict(zip(old_tail, old[len(streams._STREAM_ORDER) + 1 :]))
    decisions, now = streams.stream_seeds(11)
    assert decisions.spawn_key == old[len(streams._STREAM_ORDER)].spawn_key
    assert set(now) == set(before) | {"send"}
    for name, seq in before.items():
        assert now[name].spawn_key == seq.spawn_key, name


def test_without_send_a_capture_costs_the_robot_nothing():
    eng = Engine(constant_profile(40, 5, 10), 10)
    assert eng._send is None and not eng.robot.settle
    assert eng.robot.run().__name__ == "_run_measured"
    assert Engine(_with_send(constant_profile(40, 5, 10), 1.0), 10).robot.settle


def test_a_hold_between_steps_delays_the_next_step():
    env, robot = _robot(2)

    def hook(a, i):
        if i == 1:
            robot.hold(3.0)  # a request sent as action 1 starts: the real client sends before env.step

    robot.on_start = hook
    robot.extend(Action(0, 0.0, 0.0) for _ in range(2))
    env.process(robot.run())
    env.run(until=robot.done)
    # the action's span holds the send before its step, as a real run's does
    assert _ends(robot.log).tolist() == pytest.approx([10.0, 23.0])


def test_a_hold_during_a_step_is_spent_after_it():
    env, robot = _robot(2)
    robot.extend(Action(0, 0.0, 0.0) for _ in range(2))
    env.process(robot.run())

    def mid_step():
        yield env.timeout(4.0)
        robot.hold(2.0)

    env.process(mid_step())
    env.run(until=robot.done)
    assert _ends(robot.log).tolist() == pytest.approx([10.0, 22.0])


def test_a_hold_while_waiting_is_hidden_by_the_wait():
    env, robot = _robot(2)
    robot.push(Action(0, 0.0, 0.0))
    env.process(robot.run())

    def later():
        yield env.timeout(11.0)
        robot.hold(2.0)  # sent while the robot waits: done long before the next action comes
        yield env.timeout(9.0)
        robot.push(Action(1, env.now, 0.0))

    env.process(later())
    env.run(until=robot.done)
    assert _ends(robot.log).tolist() == pytest.approx([10.0, 30.0])


def test_sending_is_no_idle_time_for_a_cold_step():
    env, robot = _robot(2)
    robot.cold_draw = lambda: 25.0
    robot.on_start = lambda a, i: robot.hold(robot.cold_idle_ms * 3) if i == 1 else None
    robot.extend(Action(0, 0.0, 0.0) for _ in range(2))
    env.process(robot.run())
    env.run(until=robot.done)
    # the second step waits out a send longer than the cold threshold, and still steps warm
    assert _ends(robot.log).tolist() == pytest.approx([10.0, 10.0 + robot.cold_idle_ms * 3 + 10.0])


def test_a_robot_that_never_halts_pays_each_request():
    # afm+neo asks for the next chunk early, as the last one runs: one request per h actions
    p = {"h": 10, "N_eo": 3}
    base = simulate("afm+neo", constant_profile(5, 0.1, 10), actions=200, params=p).metrics
    sent = simulate("afm+neo", _with_send(constant_profile(5, 0.1, 10), 2.0), actions=200, params=p).metrics
    assert base.T_halt_ms == 0 and sent.T_halt_ms == 0
    assert sent.T_action_ms == pytest.approx(base.T_action_ms + 2.0 / 10, rel=0.02)


def test_a_halting_robot_sends_inside_its_halt():
    # sync sends at the end of its chunk, idle: the request's own leg covers the send
    p = {"h": 5}
    base = simulate("sync", constant_profile(40, 5, 10, 3.0), actions=50, params=p).metrics
    sent = simulate("sync", _with_send(constant_profile(40, 5, 10, 3.0), 2.0), actions=50, params=p).metrics
    assert sent.T_action_ms == pytest.approx(base.T_action_ms)


def test_rtc_sends_before_its_frozen_action_so_it_halts_less():
    # paper mode: at a boundary the request goes out, then the frozen action runs, then the robot halts
    p = {"mode": "paper", "s": 3, "d": 1, "chunk": 4}
    prof = constant_profile(40, 5, 10, 3.0)
    base = simulate("rtc", prof, actions=60, params=p).metrics
    sent = simulate("rtc", _with_send(prof, 2.0), actions=60, params=p).metrics
    assert sent.T_halt_ms == pytest.approx(base.T_halt_ms - 2.0, rel=0.02)
    assert sent.T_action_ms == pytest.approx(base.T_action_ms, rel=0.01)


def test_a_profile_with_send_runs_on_simpy_without_a_closed_form():
    prof = _with_send(constant_profile(40, 5, 10, 2), 1.0)
    r = simulate("sync", prof, actions=50, params={"h": 5}, deterministic=True)
    assert r.engine == "simpy" and r.closed_form is None
    assert any("send" in n for n in r.notes)
    with pytest.raises(VlatimeError, match="send"):
        simulate("sync", prof, actions=50, params={"h": 5}, engine="vector")
