"""A real run's records in the shared run format, checked on a run written by hand."""

from __future__ import annotations

import pytest

from conftest import constant_profile
from vlatime.profile.distributions import Constant
from vlatime.runtime import logs
from vlatime.runtime.convert import replay_profile, saliency_trace, to_run
from vlatime.timeline.events import EXECUTE, GENERATE, OBSERVE, PREDICTOR, TRANSPORT

MS = 1_000_000  # ns
T0 = 7_000 * MS


def _t(ms: float) -> int:
    return T0 + int(ms * MS)


def _records():
    """sync h=2 by hand: capture at 0, send at 0.1, server receives at 0.5 and decodes until 0.7,
    observe [1, 5], two Euler steps [5, 6] [6.1, 7], reply sent at 7.2, received at 7.6; actions at
    8 and 10 (2 ms each), then a second cycle whose observe was gated (vision passed)."""
    yield {"kind": "header", "role": "client", "t0_ns": T0}
    yield {"kind": "start", "t0_ns": T0}
    yield {"kind": "span", "proc": "client", "stage": "capture", "t0_ns": _t(0), "t1_ns": _t(0.05), "obs": 0}
    yield {
        "kind": "span",
        "proc": "client",
        "stage": "send",
        "t0_ns": _t(0.1),
        "t1_ns": _t(0.1),
        "obs": 0,
        "job": "chunk",
    }
    for stage, a, b in (
        ("recv", 0.5, 0.7),
        ("lane_wait", 0.7, 1),
        ("observe", 1, 5),
        ("generate", 5, 6),
        ("generate", 6.1, 7),
    ):
        yield {"kind": "span", "proc": "server", "stage": stage, "t0_ns": _t(a), "t1_ns": _t(b), "obs": 0}
    yield {"kind": "span", "proc": "net", "stage": "transport", "t0_ns": _t(0.1), "t1_ns": _t(0.5), "obs": 0}
    yield {"kind": "span", "proc": "net", "stage": "transport", "t0_ns": _t(7.2), "t1_ns": _t(7.6), "obs": 0}
    for i, s in enumerate((8, 10)):
        yield {"kind": "step", "action": i, "ms": 2.0}
        yield {
            "kind": "span",
            "proc": "client",
            "stage": "execute",
            "t0_ns": _t(s),
            "t1_ns": _t(s + 2),
            "obs": 0,
            "cycle": 0,
            "action": i,
            "capture_ns": _t(0),
            "fresh_ns": _t(0),
        }
    yield {
        "kind": "span",
        "proc": "client",
        "stage": "send",
        "t0_ns": _t(12),
        "t1_ns": _t(12),
        "obs": 1,
        "job": "stream",
        "gated": True,
    }
    for stage, a, b in (
        ("vision", 12, 13),
        ("predictor", 13, 14),
        ("observe", 14, 16),
        ("generate", 16, 17),
        ("generate", 17.5, 18.5),
    ):
        yield {"kind": "span", "proc": "server", "stage": stage, "t0_ns": _t(a), "t1_ns": _t(b), "obs": 1}
    yield {
        "kind": "decide",
        "obs": 1,
        "first": 2,
        "action_norm": 0.5,
        "embedding_change": 1.25,
        "eta": 4.43,
        "went": True,
    }
    for i, s in enumerate((17, 19), start=2):
        yield {"kind": "step", "action": i, "ms": 1.5}
        yield {
            "kind": "span",
            "proc": "client",
            "stage": "execute",
            "t0_ns": _t(s),
            "t1_ns": _t(s + 2),
            "obs": 1,
            "cycle": 1,
            "action": i,
            "capture_ns": _t(12),
            "fresh_ns": _t(12),
        }
    yield {"kind": "end", "t_ns": _t(21)}


def test_records_become_the_simulators_run_format():
    run = to_run(_records())
    a = run.events.arrays()
    ex = a["stage"] == EXECUTE
    assert a["start"][ex].tolist() == pytest.approx([8, 10, 17, 19])
    assert run.capture.tolist() == pytest.approx([0, 0, 12, 12])
    assert sorted(a["start"][a["stage"] == OBSERVE].tolist()) == pytest.approx([1, 12, 14])  # vision passed: observe
    assert a["start"][a["stage"] == PREDICTOR].tolist() == pytest.approx([13])
    assert a["start"][a["stage"] == GENERATE].tolist() == pytest.approx([5, 6.1, 16, 17.5])
    assert (a["stage"] == TRANSPORT).sum() == 2  # lane_wait is not a stage of the model


def test_the_replay_gets_each_stage_in_order_at_the_servers_cadence():
    run = to_run(_records())
    d = run.durations
    assert d["observe"] == pytest.approx([4, 3])  # the gated one: vision (1) + the rest (2)
    assert d["observe_vision"] == pytest.approx([1]) and d["predictor"] == pytest.approx([1])
    # A generation's first step from its own observe's end (5 -> 6), the next from the previous one's end: 6 -> 7.
    assert d["expert_step_chunk"] == pytest.approx([1, 1])
    # Stream forwards alike: 17 -> 18.5 (the frame's send between them is the server's per action).
    assert d["expert_step"] == pytest.approx([1, 1.5])
    assert d["execute"] == pytest.approx([2, 2, 1.5, 1.5])
    # The request's way runs from its capture (0) to its model work starting on an idle lane (1);
    # the reply's from the end of the model work (7) to the idle robot starting its action (8).
    assert d["transport"] == pytest.approx([1.0]) and d["reply_transport"] == pytest.approx([1.0])
    prof = replay_profile(run, constant_profile(58, 18, 27))
    assert prof.stages.observe.kind == "sequence" and prof.stages.observe.samples_ms == pytest.approx([4, 3])


def test_the_stages_tile_a_sync_halt_end_to_end():
    """From the capture to the first new action nothing falls between two stages: a request leg,
    observe, the steps and the reply leg add up to it (0 -> 8)."""
    d = to_run(_records()).durations
    assert d["transport"][0] + d["observe"][0] + sum(d["expert_step_chunk"]) + d["reply_transport"][0] == pytest.approx(
        8
    )


def test_a_request_queued_behind_another_ones_work_leaves_that_wait_to_the_simulator():
    """Obs 0 queued at 0.7 while obs 9's step ran until 0.9: the lane was busy for 0.2 of its
    0.3 ms wait, which the simulator's accelerator queues by itself; the leg keeps 0.1."""
    records = list(_records())
    records.insert(
        3, {"kind": "span", "proc": "server", "stage": "generate", "t0_ns": _t(0.2), "t1_ns": _t(0.9), "obs": 9}
    )
    assert to_run(records).durations["transport"][0] == pytest.approx(0.8)


def test_an_observation_is_timed_from_its_vision_pass_to_its_prefix_pass():
    records = list(_records())
    at = next(i for i, r in enumerate(records) if r.get("stage") == "observe" and r.get("obs") == 0)
    records[at : at + 1] = [
        {"kind": "span", "proc": "server", "stage": "vision", "t0_ns": _t(1), "t1_ns": _t(2), "obs": 0},
        {"kind": "span", "proc": "server", "stage": "observe", "t0_ns": _t(2.25), "t1_ns": _t(5), "obs": 0},
    ]
    assert to_run(records).durations["observe"][0] == pytest.approx(4)  # the hand-off between them counts


def test_a_measured_run_times_each_action_by_its_span_loop_included():
    """Back to back, an action costs the robot its whole span (env.step took 2 of the 2.5 ms)."""
    records = list(_records())
    records[0] = {**records[0], "execution": {"mode": "measured"}}
    for r in records:
        if r.get("stage") == "execute" and r["action"] == 0:
            r["t1_ns"] = r["t0_ns"] + int(2.5 * MS)
    assert to_run(records).durations["execute"] == pytest.approx([2.5, 2, 2, 2])
    assert to_run(_records()).durations["execute"] == pytest.approx([2, 2, 1.5, 1.5])  # paced: env.step alone


def test_the_runs_decisions_become_a_saliency_trace():
    an, ec = saliency_trace(to_run(_records()), n_eo=1)
    assert (an[1], ec[1]) == (0.5, 1.25)  # the first pending action at that decision: step 2 - 1


def test_a_log_file_measures_as_the_records_did(tmp_path):
    log = logs.LogFile(tmp_path / "run.jsonl")
    for r in _records():
        log.write(r)
    log.close()
    with open(tmp_path / "run.jsonl", "a") as f:
        f.write('{"kind": "span", "proc": "cli')  # a kill mid-line
    from_file = to_run(logs.read(tmp_path / "run.jsonl"))
    assert from_file.metrics() == to_run(_records()).metrics()


def test_a_gzipped_log_reads_as_the_plain_one(tmp_path):
    import gzip

    log = logs.LogFile(tmp_path / "run.jsonl")
    for r in _records():
        log.write(r)
    log.close()
    (tmp_path / "run.jsonl.gz").write_bytes(gzip.compress((tmp_path / "run.jsonl").read_bytes()))
    assert list(logs.read(tmp_path / "run.jsonl.gz")) == list(logs.read(tmp_path / "run.jsonl"))


def _sent_until(records, ends: dict[int, float]):
    """`records` with each observation's send span ending at `ends[obs]` (ms)."""
    for r in records:
        if r.get("stage") == "send" and r["obs"] in ends:
            r = {**r, "t1_ns": _t(ends[r["obs"]])}
        yield r


def test_a_log_that_stamped_each_send_once_measures_no_send():
    assert "send" not in to_run(_records()).durations


def test_a_send_runs_from_the_capture_to_the_request_written():
    # obs 0 captured at 0, sent at 0.1 and written by 0.9; obs 1 captured at 11.8, written by 12.6
    capture = {"kind": "span", "proc": "client", "stage": "capture", "t0_ns": _t(11.8), "t1_ns": _t(11.9), "obs": 1}
    run = to_run(_sent_until([*_records(), capture], {0: 0.9, 1: 12.6}))
    assert run.durations["send"] == pytest.approx([0.9, 0.8])
    assert run.durations["transport"] == to_run(_records()).durations["transport"]


def test_a_resend_and_an_uncaptured_request_cost_the_robot_no_send():
    records = list(_sent_until(_records(), {0: 0.9}))
    resend = {**next(r for r in records if r.get("stage") == "send"), "t0_ns": _t(3), "t1_ns": _t(3.5)}
    ask = {**resend, "obs": -1, "job": "get_actions"}
    assert to_run([*records, resend, ask]).durations["send"] == pytest.approx([0.9])


def test_the_replay_leaves_sends_to_the_runs_own_actions():
    # the run's action spans hold the sends made in them: the replay must not pay them twice
    run = to_run(_sent_until(_records(), {0: 0.9}))
    prof = constant_profile(58, 18, 27, send=Constant(value_ms=0.5))
    assert replay_profile(run, prof).stages.send is None


def test_a_run_counts_the_sends_its_actions_held():
    # obs 0's send (0.1) came before any action; a capture and send of obs 5 inside action 1's span (10-12)
    extra = [
        {"kind": "span", "proc": "client", "stage": "capture", "t0_ns": _t(10.1), "t1_ns": _t(10.2), "obs": 5},
        {
            "kind": "span",
            "proc": "client",
            "stage": "send",
            "t0_ns": _t(10.2),
            "t1_ns": _t(10.8),
            "obs": 5,
            "job": "stream",
        },
    ]
    run = to_run(_sent_until([*_records(), *extra], {0: 0.9}))
    assert run.durations["send"] == pytest.approx([0.9, 0.7]) and run.sends_in_actions == 1
    assert to_run(_records()).sends_in_actions == 0


def _span(proc: str, stage: str, a: float, b: float, obs: int, **extra) -> dict:
    return {"kind": "span", "proc": proc, "stage": stage, "t0_ns": _t(a), "t1_ns": _t(b), "obs": obs, **extra}


def _mailbox_records():
    """Two get_actions by hand (measured): ask -1 is answered at 5, decoded at 6 while action 0's
    env.step runs (4-9.4), delivered at 9.5; ask -2 is answered at 20, decoded at 20.5 and
    delivered at 20.6 to an idle client."""
    yield {"kind": "header", "role": "client", "t0_ns": T0, "execution": {"mode": "measured"}}
    yield {"kind": "start", "t0_ns": T0}
    for ask, sent, (answered, decoded, delivered) in ((-1, 0.0, (5, 6, 9.5)), (-2, 9.6, (20, 20.5, 20.6))):
        yield _span("client", "send", sent, sent, ask, job="get_actions")
        yield _span("client", "recv", decoded, delivered, ask)
        yield _span("server", "recv", sent + 0.3, sent + 0.4, ask)
        for stage, a in (("observe", 1), ("generate", 3)):
            yield _span("server", stage, sent + a, sent + a + 1, ask)
        yield _span("net", "transport", sent, sent + 0.3, ask)
        yield _span("net", "transport", answered, delivered, ask)
    yield {"kind": "step", "action": 0, "ms": 5.4}
    yield _span("client", "execute", 4, 9.4, 0, cycle=0, action=0, capture_ns=_t(0), fresh_ns=_t(0))


def test_a_mailbox_answer_that_came_during_a_step_leaves_the_wait_for_it_to_the_simulator():
    """The simulator's mailbox client takes an answer that came during a step at the step's end
    (`SimServer.get_actions`): that wait (6 -> 9.5) is no part of the reply's leg; an idle
    client's leg runs to the delivery."""
    assert to_run(_mailbox_records()).durations["reply_transport"] == pytest.approx([1.0, 0.6])
