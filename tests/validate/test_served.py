"""The served profile: stages read from real runs of a message pattern by the replay's own rules."""

from __future__ import annotations

import pytest

from conftest import constant_profile
from vlatime.errors import VlatimeError
from vlatime.runtime import logs
from vlatime.runtime.convert import to_run
from vlatime.validate.served import MIN_SPLIT_SAMPLES, SERVED_STAGES, from_runs, patterns

MS = 1_000_000
T0 = 5_000 * MS


def _t(ms: float) -> int:
    return T0 + int(ms * MS)


def _span(proc, stage, a, b, obs=0, **extra):
    return {"kind": "span", "proc": proc, "stage": stage, "t0_ns": _t(a), "t1_ns": _t(b), "obs": obs, **extra}


def _cycle(obs: int, at: float, written: float = 0.2) -> list[dict]:
    """One sync cycle from `at`: capture, send (written `written` ms after the capture), the
    server's pieces, the reply, two actions."""
    s = at
    out = [
        _span("client", "capture", s, s + 0.1, obs),
        _span("client", "send", s + 0.2, s + max(0.2, written), obs, job="chunk"),
        _span("server", "recv", s + 0.5, s + 0.8, obs),
        _span("server", "lane_wait", s + 0.9, s + 1.0, obs),
        _span("server", "vision", s + 1.0, s + 3.0, obs),
        _span("server", "observe", s + 3.0, s + 6.0, obs),
        _span("server", "generate", s + 6.5, s + 7.5, obs),
        _span("server", "generate", s + 7.6, s + 8.5, obs),
        _span("client", "recv", s + 9.0, s + 9.2, obs),
        _span("net", "transport", s + 0.2, s + 0.5, obs),
        _span("net", "transport", s + 8.7, s + 9.2, obs),
    ]
    for i, e in enumerate((9.5, 12.5)):
        a = 2 * obs + i
        out.append({"kind": "step", "action": a, "ms": 2.5})
        out.append(
            _span("client", "execute", s + e, s + e + 3.0, obs, cycle=obs, action=a, capture_ns=_t(s), fresh_ns=_t(s))
        )
    return out


def _log(tmp_path, cycles=3, written=0.2):
    records = [
        {"kind": "header", "role": "client", "t0_ns": T0, "execution": {"mode": "measured"}},
        {"kind": "start", "t0_ns": T0},
    ]
    for k in range(cycles):
        records += _cycle(k, 16.0 * k, written)
    log = logs.LogFile(tmp_path / "client.jsonl")
    for r in records:
        log.write(r)
    log.close()
    return tmp_path / "client.jsonl"


def test_a_served_profile_has_the_replays_stages(tmp_path):
    path = _log(tmp_path)
    d = to_run(logs.read(path)).durations
    p = from_runs(constant_profile(58, 18, 27), "chunk", [path])
    for name in d:
        if name in SERVED_STAGES:
            assert getattr(p.stages, name).kind == "empirical"
            assert sorted(getattr(p.stages, name).samples_ms) == pytest.approx(sorted(d[name]))
    # The hand-offs are in them: observe from vision to prefix pass, the first step from observe's end.
    assert p.stages.observe.mean() == pytest.approx(5.0)
    assert p.stages.expert_step_chunk.mean() == pytest.approx(1.25)  # (7.5 - 6) and (8.5 - 7.5)
    assert p.stages.execute.mean() == pytest.approx(3.0)  # the action's span, loop included
    # A request's leg from the idle robot's last action (0.5 ms before the capture, but in the
    # first cycle) to the model's start; a reply's from its end to the idle robot's next action.
    assert sorted(p.stages.transport.samples_ms) == pytest.approx([1.0, 1.5, 1.5])
    assert p.stages.reply_transport.mean() == pytest.approx(1.0)
    assert p.name.endswith("(served, chunk)") and "Served profile (chunk pattern)" in p.source.notes


def test_a_stage_no_pattern_run_measured_keeps_the_in_process_one(tmp_path):
    base = constant_profile(58, 18, 27)
    p = from_runs(base, "chunk", [_log(tmp_path)])
    assert p.stages.predictor == base.stages.predictor
    assert p.stages.denoise_steps == base.stages.denoise_steps


def test_runs_without_an_observe_make_no_profile(tmp_path):
    log = logs.LogFile(tmp_path / "empty.jsonl")
    log.write({"kind": "header", "role": "client", "t0_ns": T0})
    log.close()
    with pytest.raises(VlatimeError, match="measured no observe"):
        from_runs(constant_profile(58, 18, 27), "chunk", [tmp_path / "empty.jsonl"])


def test_each_pipeline_is_profiled_by_its_message_pattern():
    assert patterns(["sync", "rtc", "vlash"]) == ["chunk"]
    assert patterns(["afm+aeo"]) == ["stream"]
    assert patterns(["afm", "smolvla", "temporal-ensembling"]) == ["chunk", "stream"]


def _cold_log(tmp_path, cycles):
    """`_log`, with each cycle's second action (right after the first: warm) 0.5 ms shorter
    than its first (after the halt for the chunk: cold)."""
    path = _log(tmp_path, cycles)
    records = list(logs.read(path))
    for r in records:
        if r.get("kind") == "span" and r["stage"] == "execute" and r["action"] % 2 == 1:
            r["t1_ns"] -= MS // 2
    out = logs.LogFile(tmp_path / "cold.jsonl")
    for r in records:
        out.write(r)
    out.close()
    return tmp_path / "cold.jsonl"


def test_the_idle_before_each_action_is_read_from_the_spans(tmp_path):
    run = to_run(logs.read(_cold_log(tmp_path, 3)))
    # the first action; the second right after it; the next cycle's first after the halt
    assert run.idle_before[:3] == [float("inf"), pytest.approx(0.0), pytest.approx(10.5)]
    assert len(run.idle_before) == len(run.durations["execute"])


def test_a_served_profile_tells_cold_actions_from_warm_ones(tmp_path):
    p = from_runs(constant_profile(58, 18, 27), "chunk", [_cold_log(tmp_path, MIN_SPLIT_SAMPLES)])
    assert p.stages.execute.samples_ms == pytest.approx([2.5] * MIN_SPLIT_SAMPLES)  # warm: back to back
    assert p.stages.execute_cold.samples_ms == pytest.approx([3.0] * MIN_SPLIT_SAMPLES)  # after each halt
    assert "execute_cold" in p.source.notes and sorted(p.raw_samples["execute_cold"]) == [3.0] * MIN_SPLIT_SAMPLES


def test_too_few_of_either_kind_keeps_one_execute(tmp_path):
    from vlatime.profile.distributions import Constant

    # a base that had cold steps loses them with its execute: the runs' one execute holds every action
    base = constant_profile(58, 18, 27, execute_cold=Constant(value_ms=40.0))
    p = from_runs(base, "chunk", [_cold_log(tmp_path, MIN_SPLIT_SAMPLES - 1)])
    assert p.stages.execute_cold is None
    assert sorted(p.stages.execute.samples_ms) == pytest.approx(sorted([2.5, 3.0] * (MIN_SPLIT_SAMPLES - 1)))


def test_the_replay_keeps_every_action_in_order(tmp_path):
    from vlatime.profile.distributions import Constant
    from vlatime.runtime.convert import replay_profile

    run = to_run(logs.read(_cold_log(tmp_path, MIN_SPLIT_SAMPLES)))
    # a served profile with cold steps of its own: the replay still steps the run's actions in order
    st = replay_profile(run, constant_profile(58, 18, 27, execute_cold=Constant(value_ms=40.0))).stages
    assert st.execute_cold is None
    assert st.execute.samples_ms == pytest.approx([3.0, 2.5] * MIN_SPLIT_SAMPLES)


@pytest.mark.parametrize(
    "idle, split",
    [
        ([float("inf"), 0.0, 5.0, 0.2], ([2.0, 4.0], [1.0, 3.0])),
        ([float("inf"), float("nan"), 5.0, 0.2], None),  # an action with no span: no split
        ([float("inf"), 0.0], None),  # fewer idle times than actions
    ],
)
def test_split_execute_by_the_idle_threshold(idle, split, monkeypatch):
    import vlatime.validate.served as served

    monkeypatch.setattr(served, "MIN_SPLIT_SAMPLES", 2)
    assert served.split_execute([1.0, 2.0, 3.0, 4.0], idle) == split


def test_a_served_profile_measures_the_robots_send(tmp_path):
    (tmp_path / "new").mkdir()
    (tmp_path / "old").mkdir()
    p = from_runs(constant_profile(58, 18, 27), "chunk", [_log(tmp_path / "new", written=0.7)])
    assert p.stages.send.samples_ms == pytest.approx([0.7] * 3)
    # a log from before the send's end was stamped has none, and the profile none either
    assert from_runs(constant_profile(58, 18, 27), "chunk", [_log(tmp_path / "old")]).stages.send is None
