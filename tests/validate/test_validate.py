"""`vlatime validate` end to end on the tiny preset: every pipeline for real,
its log, its checks, its report; faults; a kill -9 in the middle.

Timings are not asserted (the machine is noisy): what is checked is what must
hold of any real run. Every executed action appears exactly once, nothing
overlaps on the accelerator lane, and the log measures as the live run did.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vlatime.runtime import logs
from vlatime.runtime.convert import to_run

pytestmark = [pytest.mark.torch, pytest.mark.robosuite]

ROOT = Path(__file__).resolve().parents[2]
LANE = ("vision", "observe", "predictor", "generate")


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    from vlatime.commands.validate import validate

    out = tmp_path_factory.mktemp("validation")
    return validate("all", "pi05", "tiny", actions=24, out=str(out), seeds=2)


def _executions(log: Path) -> list[int]:
    return [r["action"] for r in logs.read(log) if r.get("kind") == "span" and r.get("stage") == "execute"]


def test_every_pipeline_ran_and_was_checked(validated):
    from vlatime.simulate.comparison import COMPARISON

    assert validated.failures == {}
    assert {c.pipeline for c in validated.checks} == {n for n, _ in COMPARISON}  # 'all' is Table 1's rows
    for c in validated.checks:
        assert c.measured.metrics.actions == 24
        assert {r["metric"] for r in c.fidelity.rows} >= {"T_action_ms", "T_halt_ms", "O_oe_ms", "staleness_p95_ms"}


def test_every_executed_action_appears_exactly_once(validated):
    for c in validated.checks:
        assert _executions(Path(c.log)) == list(range(24)), c.label


def test_spans_never_overlap_on_the_lane(validated):
    spans = sorted(
        (r["t0_ns"], r["t1_ns"])
        for r in logs.read(logs.stored(validated.out / "runs" / "server.jsonl"))
        if r.get("kind") == "span" and r.get("stage") in LANE
    )
    assert spans and all(a1 <= b0 for (_, a1), (b0, _) in zip(spans, spans[1:]))


def test_the_log_measures_as_the_live_run_did(validated):
    for c in validated.checks:
        live = json.loads((Path(c.log).parent / "result.json").read_text())["metrics"]
        again = to_run(logs.read(c.log)).metrics()
        assert again.T_action_ms == live["T_action_ms"] and again.T_halt_ms == live["T_halt_ms"], c.label
        assert again.staleness_ms == live["staleness_ms"], c.label


def test_the_report_folder(validated):
    files = set(validated.files)
    assert {"index.md", "index.html", "fidelity.csv", "parity.png", "validation.json"} <= files
    for c in validated.checks:
        from vlatime.simulate.run import slug

        assert f"{slug(c.label)}/timeline.png" in files and f"{slug(c.label)}/trace.json" in files
    manifest = json.loads((validated.out / "validation.json").read_text())
    assert set(manifest["pipelines"]) == {c.label for c in validated.checks}
    for c in validated.checks:
        assert manifest["pipelines"][c.label]["stage_drift"] == pytest.approx(c.drift)


def test_each_run_sets_its_model_stages_against_the_profile(validated):
    import numpy as np

    from vlatime.profile.schema import COLD_IDLE_MS, load_profile
    from vlatime.simulate.pipelines import pattern_of

    for c in validated.checks:
        # Each pipeline is predicted from the served profile of its message pattern.
        served = load_profile(validated.out / f"profile-served-{pattern_of(c.pipeline)}.json")
        assert c.predicted_from == served.name
        stages = served.stages
        run = to_run(logs.read(Path(c.log)))
        assert "observe" in c.drift and set(c.drift) <= set(run.durations)
        for name, d in c.drift.items():
            want = getattr(stages, name).mean()
            if name == "execute" and stages.execute_cold is not None:
                # against the run's own mix: a step after the robot idled is set against the cold mean
                cold = [g >= COLD_IDLE_MS for g in run.idle_before]
                want = np.mean([stages.execute_cold.mean() if k else stages.execute.mean() for k in cold])
            if name == "execute" and stages.send is not None:
                # and with the sends its actions' spans held
                want += stages.send.mean() * run.sends_in_actions / len(run.durations["execute"])
            assert d == pytest.approx(np.mean(run.durations[name]) / want - 1.0)
        assert c.drifted == any(
            abs(d) > 0.10
            for k, d in c.drift.items()
            if k in ("observe", "expert_step", "expert_step_chunk", "guided_step")
        )
        rows = {r["metric"]: r for r in c.fidelity.rows}
        assert rows["T_action_ms"]["at_run_speed"] > 0 and "at_run_speed_error" in rows["T_halt_ms"]


def test_faults_are_survived_and_logged(validated, tmp_path):
    from vlatime.commands.validate import validate

    faults = ["slow-step@5:150ms", "drop-reply@8", "malformed@10", "server-restart@14"]
    v = validate(
        "sync,afm",
        "pi05",
        "tiny",
        actions=24,
        out=str(tmp_path),
        seeds=1,
        profile=str(validated.out / "profile.json"),
        faults=faults,
        reply_timeout_ms=1500.0,
    )
    assert v.failures == {}
    for c in v.checks:
        whats = " | ".join(c.faults)
        for kind in ("slow-step@5", "drop-reply", "malformed@10", "server-restart@14", "link main up"):
            assert kind in whats, (c.label, whats)
        assert _executions(Path(c.log)) == list(range(24)), c.label
    assert v.server_restarts == 2  # one restart per pipeline's run


def test_a_validate_killed_with_9_keeps_its_finished_pipelines(validated, tmp_path):
    profile = str(validated.out / "profile.json")
    # Temporal ensembling pays a whole inference per action: the kill lands in its run.
    cmd = [
        sys.executable,
        "-m",
        "vlatime",
        "validate",
        "-p",
        "sync,temporal-ensembling",
        "--preset",
        "tiny",
        "-n",
        "120",
        "--seeds",
        "1",
        "--profile",
        profile,
        "--out",
        str(tmp_path),
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    first = tmp_path / "runs" / "sync-h-4-chunk-4" / "result.json"  # sync at the tiny model's chunk of 4
    try:
        deadline = time.monotonic() + 300
        while not first.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)  # polling for the file the run writes when it is done
        assert first.exists() and proc.poll() is None
        os.killpg(proc.pid, signal.SIGKILL)  # validate, its server and its client at once
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    kept = json.loads(first.read_text())
    assert kept["metrics"]["actions"] == 120
    before = first.stat().st_mtime_ns
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert first.stat().st_mtime_ns == before  # the finished run was kept, not run again
    assert (tmp_path / "runs" / "temporal-ensembling-chunk-4" / "result.json").exists()
