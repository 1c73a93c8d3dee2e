"""One real run of a pipeline against the running server, kept in its folder.

A run is reused when its folder holds a finished one with the same spec
(`inputs.run_key`), so a rerun of a validation skips what it already measured,
and runs again what changed. Both the pipelines' runs (`vlatime.validate.run`)
and the runs a served profile measures (`vlatime.validate.served`) are made here.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from vlatime.atomic import write_text
from vlatime.runtime import logs
from vlatime.runtime.client.client import ClientSpec
from vlatime.validate import inputs, supervise


@dataclass
class RealRun:
    """A finished run: its log, and the machine's load before and after it."""

    log: Path
    load_before: float
    load_after: float


def _load() -> float:
    return os.getloadavg()[0]


def real_run(
    folder: Path, name: str, params: dict, uri: str, prof_path: Path, args: dict, execute: Optional[str] = None
) -> tuple[Optional[RealRun], Optional[str]]:
    """Run pipeline `name` with `params` for real into `folder` (unless a run with the same
    spec finished there); returns the run, or None and why it failed. `args` are the
    validation's settings (actions, execute, faults, cores, seed, timeouts, model)."""
    folder.mkdir(parents=True, exist_ok=True)
    log, result = folder / "client.jsonl", folder / "result.json"
    load_file = folder / "load.json"
    spec = ClientSpec(
        pipeline=name,
        params=params,
        profile=str(prof_path),
        uri=uri,
        actions=args["actions"],
        execute=execute or args["execute"],
        log=str(log),
        result=str(result),
        faults=list(args["faults"]),
        cores=list(args["client_cores"]) or None,
        seed=args["seed"],
        reply_timeout_ms=args["reply_timeout_ms"],
    )
    key = inputs.run_key(spec, args)
    if not inputs.reusable(folder, key):
        # Another spec's run (or one cut off by a kill) is this folder's, and starts over.
        for f in (result, log, logs.stored(log), load_file):
            f.unlink(missing_ok=True)
        write_text(folder / "run.json", json.dumps(key, indent=1, sort_keys=True) + "\n")
        before = _load()
        why = supervise.run_client(spec, folder, args["client_cores"], args["timeout_s"])
        write_text(load_file, json.dumps({"before": before, "after": _load()}) + "\n")
        if why is not None:
            return None, why
        logs.compress(log)  # finished: kept compressed, read as it is
    load = json.loads(load_file.read_text()) if load_file.is_file() else {"before": 0.0, "after": 0.0}
    return RealRun(logs.stored(log), load["before"], load["after"]), None


#: A served profile's pattern runs are kept beside the pipelines' under this prefix.
PATTERN_RUN_PREFIX = "profile-"


def pipeline_runs(folder: Path) -> list[tuple[Path, ClientSpec]]:
    """The pipelines' runs a validation folder holds (`runs/<run>/spec.json`; the served
    profiles' pattern runs left out), with the spec each ran, in folder order."""
    out = []
    for run in sorted((folder / "runs").iterdir()):
        spec = run / "spec.json"
        if spec.is_file() and not run.name.startswith(PATTERN_RUN_PREFIX):
            out.append((run, ClientSpec.model_validate_json(spec.read_text())))
    return out
