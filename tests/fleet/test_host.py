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


def _costs(cores: int, steps: list[tuple[float, float]], cold_ms: float = 100.0) -> list[float]:
    """The work each (start, warm ms) step was charged on a host of `cores`: `cold_ms` where
    its core was cold (each starts on its own process, as robots do)."""
    env = simpy.Environment()
    host = SharedCores(env, cores)
    cost = [0.0] * len(steps)

    def one(i, at, ms):
        yield env.timeout(at)
        cost[i] = ms if not host.cold() else cold_ms
        yield from host.work(ms, lambda: cold_ms)

    for i, (at, ms) in enumerate(steps):
        env.process(one(i, at, ms))
    env.run()
    assert host.cold_steps == sum(c == cold_ms for c in cost)
    return cost


def test_a_step_after_the_core_idled_is_cold_and_one_back_to_back_warm():
    # the first finds the core idle since the host started (cold: 1-101); the second starts as
    # it ends (warm: 101-103); the third after a 0.5 ms gap (< COLD_IDLE_MS) is warm, the fourth
    # after 5 ms cold
    assert _costs(1, [(1.0, 2.0), (101.0, 2.0), (103.5, 2.0), (110.5, 2.0)]) == [100.0, 2.0, 2.0, 100.0]


def test_a_step_beside_a_running_one_on_one_core_is_warm():
    # the core idled before the first (cold); the second joins it on a busy core
    assert _costs(1, [(2.0, 10.0), (5.0, 3.0)]) == [100.0, 3.0]


def test_a_step_at_the_hosts_start_is_warm():
    assert _costs(1, [(0.0, 2.0)]) == [2.0]


def test_with_a_free_core_a_step_takes_the_core_freed_last():
    # two cores, cold costs 5: A (1-6) and B (2-7) find cores unused since the start: cold.
    # C at 7.5 takes B's core, idle 0.5 ms: warm (7.5-8.5). D at 8 finds one core busy (C's)
    # and A's idle since 6: cold. E at 9 takes C's core, freed at 8.5: warm.
    steps = [(1.0, 1.0), (2.0, 1.0), (7.5, 1.0), (8.0, 1.0), (9.0, 1.0)]
    assert _costs(2, steps, cold_ms=5.0) == [5.0, 5.0, 1.0, 5.0, 1.0]


def test_without_a_cold_cost_a_step_is_its_own_work():
    env = simpy.Environment()
    host = SharedCores(env, 1)

    def one():
        yield env.timeout(50.0)
        yield from host.work(3.0)

    env.process(one())
    env.run()
    assert env.now == pytest.approx(53.0) and host.cold_steps == 0 and host.busy_ms == pytest.approx(3.0)
