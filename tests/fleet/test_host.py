"""Robots sharing cores: processor sharing of their env.steps (`vlatime.fleet.host`)."""

from __future__ import annotations

import pytest
import simpy

from vlatime.fleet.host import SharedCores


def _ends(cores: int, steps: list[tuple[float, float]]) -> list[float]:
    """When each (start, ms of work) step ends on a host of `cores`."""
    env = simpy.Environment()
    host = SharedCores(env, cores)
    ends = [0.0] * len(steps)

    def one(i, at, ms):
        yield env.timeout(at)
        yield from host.work(ms)
        ends[i] = env.now

    for i, (at, ms) in enumerate(steps):
        env.process(one(i, at, ms))
    env.run()
    return ends


def test_a_step_alone_takes_its_own_time():
    assert _ends(1, [(2.0, 10.0)]) == [pytest.approx(12.0)]


def test_two_steps_at_once_on_one_core_each_take_twice_as_long():
    assert _ends(1, [(0.0, 10.0), (0.0, 10.0)]) == [pytest.approx(20.0), pytest.approx(20.0)]


def test_as_many_cores_as_steps_slow_none_of_them():
    assert _ends(2, [(0.0, 10.0), (0.0, 10.0)]) == [pytest.approx(10.0), pytest.approx(10.0)]
    assert _ends(4, [(0.0, 3.0), (1.0, 5.0), (2.0, 7.0)]) == [
        pytest.approx(3.0),
        pytest.approx(6.0),
        pytest.approx(9.0),
    ]


def test_a_step_that_arrives_later_shares_only_while_both_run():
    # A runs alone for 5 ms, then A and B at half speed: A's last 5 ms take 10; B has 5 left alone.
    assert _ends(1, [(0.0, 10.0), (5.0, 10.0)]) == [pytest.approx(15.0), pytest.approx(20.0)]


def test_three_steps_on_two_cores_advance_at_two_thirds():
    assert _ends(2, [(0.0, 6.0)] * 3) == [pytest.approx(9.0)] * 3


def test_the_work_done_is_the_steps_own_and_the_peak_is_counted():
    env = simpy.Environment()
    host = SharedCores(env, 1)

    def one(ms):
        yield from host.work(ms)

    for ms in (1.0, 2.0, 3.0):
        env.process(one(ms))
    env.run()
    assert host.busy_ms == pytest.approx(6.0) and host.peak == 3 and host.running == 0
    assert env.now == pytest.approx(6.0)  # one core, always busy: the work back to back


def test_no_work_takes_no_time():
    assert _ends(1, [(3.0, 0.0)]) == [pytest.approx(3.0)]


def test_steps_late_in_a_long_run_still_finish():
    # far from zero a float's rounding leaves a little of a finished step: it must not loop
    assert _ends(1, [(1e9, 0.1), (1e9, 0.3)]) == [pytest.approx(1e9 + 0.2), pytest.approx(1e9 + 0.4)]


@pytest.mark.parametrize("cores", [0, -1, 1.5, True, None])
def test_a_host_has_one_core_or_more(cores):
    with pytest.raises(ValueError, match="one core or more"):
        SharedCores(simpy.Environment(), cores)
