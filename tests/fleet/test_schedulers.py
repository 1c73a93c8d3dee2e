"""The batching policies on a bare clock: who runs when, with whom, for how long, and what is counted.

Each test drives a scheduler with hand-made passes (the calls a robot's
server makes) and a fake batch cost, one behaviour per test.
"""

from __future__ import annotations

import pytest

from vlatime.fleet.schedulers import Occupancy, Port, parse_batching
from vlatime.simulate.clock import SimClock
from vlatime.timeline.events import GENERATE, OBSERVE, EventLog


class FakeCost:
    """An iteration of b >= 2 pieces lasts `per_b[b]` ms (default 10 b); every call is recorded."""

    def __init__(self, per_b=None):
        self.per_b = per_b or {}
        self.calls = []

    def draw(self, kind, b):
        self.calls.append((kind, b))
        return self.per_b.get(b, 10.0 * b)


def rig(policy: str, robots: int = 3, detailed: bool = False, cost=None):
    env = SimClock()
    occ = Occupancy()
    sched = parse_batching(policy).make(env, cost or FakeCost(), occ)
    lanes = {s: sched for s in (0, 1, 3)}
    ports = [Port(env, EventLog(), lanes, detailed) for _ in range(robots)]
    return env, sched, occ, ports


def ask(env, port, at, stage, pieces, kind, record, name, on_start=None, actions=None):
    """A process asking `port` for a pass at time `at`; records (name, start of its first piece, ends)."""

    def proc():
        if at:
            yield env.timeout(at)
        asked = env.now
        ends = yield from port.run(stage, pieces, 0, 0, actions=actions, on_start=on_start, kind=kind)
        record.append((name, asked, ends))

    env.process(proc())


# -- fifo ---------------------------------------------------------------------------------


def test_fifo_runs_whole_passes_in_the_order_asked():
    env, sched, _, ports = rig("fifo")
    rec = []
    ask(env, ports[0], 0, GENERATE, [5.0, 5.0], "expert_step", rec, "a")
    ask(env, ports[1], 1, OBSERVE, [3.0], "observe", rec, "b")
    ask(env, ports[2], 2, GENERATE, [1.0], "expert_step", rec, "c")
    env.run()
    assert rec == [("a", 0, [5.0, 10.0]), ("b", 1, [13.0]), ("c", 2, [14.0])]


def test_fifo_counts_each_pass_wait_and_each_robots_share():
    env, sched, occ, ports = rig("fifo")
    rec = []
    ask(env, ports[0], 0, GENERATE, [5.0, 5.0], "expert_step", rec, "a")
    ask(env, ports[1], 1, OBSERVE, [3.0], "observe", rec, "b")
    env.run()
    assert list(ports[0].waits) == [0.0] and list(ports[1].waits) == [9.0]
    assert ports[0].share == 10.0 and ports[1].share == 3.0
    assert occ.busy_ms(env.now) == 13.0
    assert sched.iterations == 2 and sched.pieces == 2  # a fifo pass is one iteration of one


def test_fifo_a_pass_nobody_contends_costs_no_event():
    env, sched, _, ports = rig("fifo")
    gen = ports[0].run(OBSERVE, [4.0], 0, 0, kind="observe")
    with pytest.raises(StopIteration) as done:  # a free lane, and the clock skips what nothing interrupts
        next(gen)
    assert done.value.value == [4.0] and env.now == 4.0 and not sched.lane.busy


def test_fifo_hands_every_end_over_at_once():
    env, _, _, ports = rig("fifo")
    got = []
    ask(env, ports[0], 0, GENERATE, [2.0, 2.0, 2.0], "expert_step", [], "a", on_start=got.append)
    env.run()
    assert got == [[2.0, 4.0, 6.0]]


# -- static -------------------------------------------------------------------------------


def test_static_runs_a_full_batch_at_once_in_lockstep():
    cost = FakeCost({3: 7.0})
    env, sched, _, ports = rig("static:3:100", cost=cost)
    rec = []
    for i, p in enumerate(ports):
        ask(env, p, 0, GENERATE, [2.0, 2.0], "expert_step", rec, i)
    env.run()
    assert sorted(rec) == [(i, 0, [7.0, 14.0]) for i in range(3)]
    assert cost.calls == [("expert_step", 3)] * 2
    assert sched.iterations == 2 and sched.pieces == 6


def test_static_runs_what_waited_the_timeout():
    env, _, _, ports = rig("static:4:25")
    rec = []
    ask(env, ports[0], 0, OBSERVE, [3.0], "observe", rec, "a")
    ask(env, ports[1], 10, OBSERVE, [4.0], "observe", rec, "b")
    env.run()
    assert sorted(rec) == [("a", 0, [45.0]), ("b", 10, [45.0])]  # a batch of 2 from t=25: 20 ms


def test_static_a_lone_pass_costs_its_own_draw_after_the_timeout():
    cost = FakeCost()
    env, _, _, ports = rig("static:4:25", cost=cost)
    rec = []
    ask(env, ports[0], 0, OBSERVE, [3.0], "observe", rec, "a")
    env.run()
    assert rec == [("a", 0, [28.0])] and cost.calls == []


def test_static_never_mixes_kinds():
    cost = FakeCost()
    env, sched, _, ports = rig("static:2:0", cost=cost)
    rec = []
    ask(env, ports[0], 0, OBSERVE, [3.0], "observe", rec, "o")
    ask(env, ports[1], 0, GENERATE, [5.0], "expert_step", rec, "g")
    env.run()
    assert cost.calls == [] and sched.iterations == 2
    assert sorted(rec) == [("g", 0, [8.0]), ("o", 0, [3.0])]


def test_static_lets_nothing_join_a_running_batch():
    env, _, _, ports = rig("static:3:0")
    rec = []
    ask(env, ports[0], 0, GENERATE, [5.0, 5.0], "expert_step", rec, "a")
    ask(env, ports[1], 1, GENERATE, [5.0], "expert_step", rec, "b")
    env.run()
    assert sorted(rec) == [("a", 0, [5.0, 10.0]), ("b", 1, [15.0])]


def test_static_a_member_with_fewer_pieces_leaves_when_it_is_done():
    env, _, _, ports = rig("static:2:0")
    rec = []
    ask(env, ports[0], 0, GENERATE, [5.0, 5.0, 5.0], "expert_step", rec, "long")
    ask(env, ports[1], 0, GENERATE, [5.0], "expert_step", rec, "short")
    env.run()
    # the first iteration is a batch of 2 (20 ms), then the long pass alone at its own 5 ms
    assert sorted(rec) == [("long", 0, [20.0, 25.0, 30.0]), ("short", 0, [20.0])]


@pytest.mark.parametrize("policy", ["static:1:0", "continuous:1"])
def test_a_batch_of_one_at_a_time_keeps_fifos_times(policy):
    times = {}
    for pol in ("fifo", policy):
        env, _, _, ports = rig(pol)
        rec = []
        ask(env, ports[0], 0, GENERATE, [5.0, 5.0], "expert_step", rec, "a")
        ask(env, ports[1], 20, OBSERVE, [3.0], "observe", rec, "b")
        env.run()
        times[pol] = sorted(rec)
    assert times["fifo"] == times[policy]


# -- continuous ---------------------------------------------------------------------------


def test_continuous_lets_a_pass_join_at_the_next_iteration():
    env, _, _, ports = rig("continuous", cost=FakeCost({2: 6.0}))
    rec = []
    ask(env, ports[0], 0, GENERATE, [5.0, 5.0, 5.0], "expert_step", rec, "a")
    ask(env, ports[1], 2, GENERATE, [5.0, 5.0], "expert_step", rec, "b")
    env.run()
    assert sorted(rec) == [("a", 0, [5.0, 11.0, 17.0]), ("b", 2, [11.0, 17.0])]


def test_continuous_runs_a_waiting_prefix_pass_before_the_next_expert_step():
    env, _, _, ports = rig("continuous")
    rec = []
    ask(env, ports[0], 0, GENERATE, [5.0, 5.0], "expert_step", rec, "a")
    ask(env, ports[1], 1, OBSERVE, [3.0], "observe", rec, "b")
    env.run()
    assert sorted(rec) == [("a", 0, [5.0, 13.0]), ("b", 1, [8.0])]


def test_continuous_batches_kinds_apart():
    cost = FakeCost()
    env, _, _, ports = rig("continuous", cost=cost)
    for i, (stage, kind) in enumerate([(OBSERVE, "observe"), (OBSERVE, "observe"), (GENERATE, "expert_step")]):
        ask(env, ports[i], 0, stage, [1.0], kind, [], i)
    env.run()
    assert cost.calls == [("observe", 2)]


def test_continuous_caps_a_batch_at_b():
    cost = FakeCost()
    env, sched, _, ports = rig("continuous:2", robots=3, cost=cost)
    for i, p in enumerate(ports):
        ask(env, p, 0, GENERATE, [1.0], "expert_step", [], i)
    env.run()
    assert cost.calls == [("expert_step", 2)] and sched.iterations == 2 and sched.pieces == 3


def test_continuous_hands_each_end_over_as_its_iteration_starts():
    env, _, _, ports = rig("continuous")
    got = []
    ask(
        env,
        ports[0],
        0,
        GENERATE,
        [2.0, 2.0, 2.0],
        "expert_step",
        [],
        "a",
        on_start=lambda ends: got.append((env.now, ends)),
    )
    env.run()
    assert got == [(0.0, [2.0]), (2.0, [4.0]), (4.0, [6.0])]


def test_a_batch_divides_its_time_among_its_members():
    env, _, occ, ports = rig("continuous", cost=FakeCost({2: 8.0}))
    ask(env, ports[0], 0, OBSERVE, [3.0], "observe", [], "a")
    ask(env, ports[1], 0, OBSERVE, [3.0], "observe", [], "b")
    env.run()
    assert ports[0].share == 4.0 and ports[1].share == 4.0 and occ.busy_ms(env.now) == 8.0


def test_a_share_under_way_counts_up_to_now():
    env, _, _, ports = rig("continuous", cost=FakeCost({2: 8.0}))
    ask(env, ports[0], 0, OBSERVE, [3.0], "observe", [], "a")
    ask(env, ports[1], 0, OBSERVE, [3.0], "observe", [], "b")
    env.run(until=2.0)
    assert ports[0].busy_ms() == pytest.approx(1.0)


# -- the log ------------------------------------------------------------------------------


def test_without_detail_a_run_of_pieces_is_one_span():
    env, _, _, ports = rig("continuous")
    ask(env, ports[0], 0, GENERATE, [2.0, 2.0, 2.0], "expert_step", [], "a")
    env.run()
    log = ports[0].log
    assert list(log.start) == [0.0] and list(log.end) == [6.0]


def test_a_run_broken_by_another_kind_is_two_spans():
    env, _, _, ports = rig("continuous")
    ask(env, ports[0], 0, GENERATE, [2.0, 2.0], "expert_step", [], "a")
    ask(env, ports[1], 1, OBSERVE, [3.0], "observe", [], "b")
    env.run()
    log = ports[0].log
    assert list(zip(log.start, log.end)) == [(0.0, 2.0), (5.0, 7.0)]


def test_with_detail_each_piece_is_a_span_with_its_action():
    env, _, _, ports = rig("continuous", detailed=True)
    ask(env, ports[0], 0, GENERATE, [2.0, 2.0], "expert_step", [], "a", actions=range(10, 12))
    env.run()
    log = ports[0].log
    assert list(log.action) == [10, 11] and list(log.end) == [2.0, 4.0]


def test_a_pass_of_no_pieces_returns_at_once():
    env, sched, _, ports = rig("static:2:50")
    rec = []
    ask(env, ports[0], 0, GENERATE, [], "expert_step", rec, "a")
    env.run()
    assert rec == [("a", 0, [])] and sched.iterations == 0
