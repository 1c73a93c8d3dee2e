"""A finished run is reused only when everything that made it is the same, its log's format too."""

from __future__ import annotations

import json

from vlatime.runtime.client.client import ClientSpec
from vlatime.runtime.client.livelog import LOG_FORMAT
from vlatime.validate.inputs import reusable, run_key

ARGS = {"model": "pi05", "preset": "tiny", "server_cores": [1]}


def _spec(tmp_path) -> ClientSpec:
    prof = tmp_path / "profile.json"
    prof.write_text("{}")
    return ClientSpec(pipeline="sync", profile=str(prof), uri="ws://x", actions=10, log=str(tmp_path / "c.jsonl"))


def test_a_run_logged_in_another_format_is_made_again(tmp_path):
    key = run_key(_spec(tmp_path), ARGS)
    assert key["log_format"] == LOG_FORMAT
    (tmp_path / "result.json").write_text("{}")
    (tmp_path / "run.json").write_text(json.dumps(key))
    assert reusable(tmp_path, key)
    older = {k: v for k, v in key.items() if k != "log_format"}  # a run made before the format was keyed
    (tmp_path / "run.json").write_text(json.dumps(older))
    assert not reusable(tmp_path, key)


def test_a_folders_pipeline_runs_leave_the_pattern_runs_out(tmp_path):
    from vlatime.validate.realrun import PATTERN_RUN_PREFIX, pipeline_runs

    spec = _spec(tmp_path)
    for name in ("sync", f"{PATTERN_RUN_PREFIX}chunk"):
        (tmp_path / "runs" / name).mkdir(parents=True)
        (tmp_path / "runs" / name / "spec.json").write_text(spec.model_dump_json())
    (tmp_path / "runs" / "server.jsonl.gz").write_bytes(b"")
    assert [(run.name, s) for run, s in pipeline_runs(tmp_path)] == [("sync", spec)]
