"""The batching lane: static and continuous batching of pieces by kind, the batch log, closing."""

from __future__ import annotations

import threading
import time

import pytest

from vlatime.runtime.logs import LogFile
from vlatime.runtime.logs import read as read_log
from vlatime.runtime.server.batcher import KIND_LANE, BatchLane, BatchLanes, Work
from vlatime.runtime.server.batching import Batching, parse
from vlatime.runtime.server.lane import LANE_STAGES, LaneClosed, Spans


class Recorder:
    """The kernels of a fake model: each iteration records who ran, and can be held."""

    def __init__(self) -> None:
        self.batches: list[tuple[str, list[str]]] = []
        self.hold = threading.Event()
        self.hold.set()
        self.entered = threading.Event()

    def kernel(self, kind: str):
        def run(members):
            self.entered.set()
            self.hold.wait(10)
            self.batches.append((kind, [m.name for m in members]))
            for m in members:
                m.left -= 1
                m.spans.add("generate", time.monotonic_ns(), time.monotonic_ns())

        return run


class Member:
    def __init__(self, rec: Recorder, kind: str, name: str, pieces: int, log: LogFile, obs: int = 0) -> None:
        self.kernel, self.name, self.left = rec.kernel(kind), name, pieces
        self.spans = Spans(log, conn=hash(name) % 100, job="chunk", obs=obs)

    def finished(self) -> bool:
        return self.left <= 0

    def result(self):
        return self.name


def _wait_queued(lane: BatchLane, n: int) -> None:
    end = time.monotonic() + 10
    while lane.queued() < n:
        assert time.monotonic() < end, "the passes never queued"
        time.sleep(0.001)


def _submit(lane, rec, log, kind, names, pieces=1):
    futures = []
    for n in names:
        futures.append(lane.submit(Work(kind, Member(rec, kind, n, pieces, log), Spans(log, obs=0))))
    return futures


def test_static_waits_for_B_passes_of_a_kind_then_runs_them_to_the_end_in_lockstep():
    rec, log = Recorder(), LogFile(None)
    lane = BatchLane("t", parse("static:3:60000"))
    a = _submit(lane, rec, log, "expert_step_chunk", ["a", "b"], pieces=2)
    o = _submit(lane, rec, log, "observe", ["o"])
    a += _submit(lane, rec, log, "expert_step_chunk", ["c"], pieces=3)
    assert [f.result(10) for f in a] == ["a", "b", "c"]
    assert rec.batches == [
        ("expert_step_chunk", ["a", "b", "c"]),
        ("expert_step_chunk", ["a", "b", "c"]),
        ("expert_step_chunk", ["c"]),  # c had a piece more; nothing joins a static batch
    ]
    assert not o[0].done()
    lane.close()
    with pytest.raises(LaneClosed):
        o[0].result(10)


def test_static_runs_what_waited_its_timeout_however_few():
    rec, log = Recorder(), LogFile(None)
    lane = BatchLane("t", parse("static:8:20"))
    t0 = time.monotonic()
    (f,) = _submit(lane, rec, log, "observe", ["only"])
    assert f.result(10) == "only"
    assert time.monotonic() - t0 >= 0.02
    assert rec.batches == [("observe", ["only"])]
    lane.close()


def test_continuous_lets_a_pass_join_the_next_iteration_of_its_kind():
    rec, log = Recorder(), LogFile(None)
    lane = BatchLane("t", parse("continuous"))
    rec.hold.clear()
    first = _submit(lane, rec, log, "expert_step", ["a"], pieces=3)
    rec.entered.wait(10)  # a's first piece is running
    later = _submit(lane, rec, log, "expert_step", ["b"], pieces=2)
    _wait_queued(lane, 1)
    rec.hold.set()
    assert first[0].result(10) == "a" and later[0].result(10) == "b"
    assert rec.batches == [("expert_step", ["a"]), ("expert_step", ["a", "b"]), ("expert_step", ["a", "b"])]
    lane.close()


def test_continuous_never_mixes_kinds_and_runs_the_longest_waiting_kind_first():
    rec, log = Recorder(), LogFile(None)
    lane = BatchLane("t", parse("continuous:2"))
    rec.hold.clear()
    futures = _submit(lane, rec, log, "observe", ["x"])
    rec.entered.wait(10)
    futures += _submit(lane, rec, log, "expert_step_chunk", ["s1", "s2", "s3"], pieces=2)
    futures += _submit(lane, rec, log, "observe", ["o1"])
    _wait_queued(lane, 4)
    rec.hold.set()
    for f in futures:
        f.result(10)
    assert rec.batches == [
        ("observe", ["x"]),
        ("expert_step_chunk", ["s1", "s2"]),  # at most 2 a batch, from the front of the queue
        ("expert_step_chunk", ["s1", "s2"]),  # back at the front: s3 still waits longest of all
        ("expert_step_chunk", ["s3"]),
        ("observe", ["o1"]),  # waiting since before s3's first step ended
        ("expert_step_chunk", ["s3"]),
    ]
    lane.close()


def test_every_iteration_is_one_batch_record_with_its_members(tmp_path):
    path = tmp_path / "server.jsonl"
    rec, log = Recorder(), LogFile(path)
    lane = BatchLane("shared", parse("static:2:60000"))
    futures = []
    for i, name in enumerate(["a", "b"]):
        m = Member(rec, "observe", name, 1, log, obs=i)
        m.spans = Spans(log, conn=7 + i, job="chunk", obs=10 + i)
        futures.append(lane.submit(Work("observe", m, m.spans)))
    for f in futures:
        f.result(10)
    lane.close()
    log.close()
    records = list(read_log(path))
    (batch,) = [r for r in records if r["kind"] == "batch"]
    assert batch["pass"] == "observe" and batch["size"] == 2 and batch["lane"] == "shared"
    assert batch["members"] == [[7, 10], [8, 11]]
    waits = [r for r in records if r.get("stage") == "lane_wait"]
    assert sorted(r["conn"] for r in waits) == [7, 8]
    assert all(w["t1_ns"] == batch["t0_ns"] for w in waits)  # each waited until the batch began
    assert batch["t0_ns"] <= batch["t1_ns"]


def test_a_failing_kernel_fails_its_batch_and_the_lane_serves_on():
    lane = BatchLane("t", Batching("continuous"))
    log = LogFile(None)

    class Broken(Member):
        def __init__(self):
            self.name, self.left, self.spans = "broken", 1, Spans(log)
            self.kernel = lambda members: 1 / 0

    with pytest.raises(ZeroDivisionError):
        lane.run(Work("observe", Broken(), Spans(log)))
    rec = Recorder()
    (f,) = _submit(lane, rec, log, "observe", ["ok"])
    assert f.result(10) == "ok"
    lane.close()


def test_closing_stops_a_batch_between_iterations_and_refuses_new_work():
    rec, log = Recorder(), LogFile(None)
    lane = BatchLane("t", parse("continuous"))
    rec.hold.clear()
    (f,) = _submit(lane, rec, log, "expert_step", ["long"], pieces=50)
    rec.entered.wait(10)
    closer = threading.Thread(target=lane.close, args=(5.0,))
    closer.start()
    rec.hold.set()
    closer.join(10)
    with pytest.raises(LaneClosed):
        f.result(10)
    assert len(rec.batches) < 50
    (g,) = _submit(lane, rec, log, "expert_step", ["late"])
    with pytest.raises(LaneClosed):
        g.result(1)


def test_lanes_map_each_kind_to_its_stage_lane():
    shared = BatchLanes(parse("continuous"))
    assert len({id(shared[s]) for s in LANE_STAGES}) == 1
    per = BatchLanes(parse("continuous"), "per-stage")
    assert {k: per.of(k).name for k in KIND_LANE} == KIND_LANE
    with pytest.raises(ValueError):
        BatchLane("x", parse("fifo"))
    shared.close(1)
    per.close(1)
