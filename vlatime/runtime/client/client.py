"""One real run: a pipeline's own rules driving robosuite against a live server.

`run_client(spec)` builds the live world, starts the pipeline exactly as
`simulate()` does, runs until `actions` have executed, and measures the run
with `metrics.compute`. `python -m vlatime.runtime.client.client SPEC.json` does the
same in a process of its own, pinned to the spec's cores, and writes the
result beside the log: `vlatime validate` runs every pipeline that way, so a
crash or a kill loses only that pipeline.
"""

from __future__ import annotations

import os
import sys

from vlatime.runtime.threads import THREAD_VARS

if __name__ == "__main__":
    # The robot's own process: one BLAS/OpenMP thread, as the profile timed execute. The
    # variables are read once, when numpy and mujoco load, so they are set before the imports below.
    os.environ.update(dict.fromkeys(THREAD_VARS, "1"))

import json  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Callable, Optional  # noqa: E402

import numpy as np  # noqa: E402
from pydantic import BaseModel, ConfigDict, Field  # noqa: E402

from vlatime.atomic import write_text  # noqa: E402
from vlatime.profile.schema import load_profile  # noqa: E402
from vlatime.runtime.client import faults as faults_mod  # noqa: E402
from vlatime.runtime.client.clock import LiveEnvironment  # noqa: E402
from vlatime.runtime.client.livelog import LiveLog  # noqa: E402
from vlatime.runtime.client.world import LiveWorld  # noqa: E402
from vlatime.simulate.run import pipeline_class, resolve_execution, resolve_params  # noqa: E402


class ClientSpec(BaseModel):
    """What one real run is: the pipeline, against which server, for how long."""

    model_config = ConfigDict(extra="forbid")

    pipeline: str
    params: dict = Field(default_factory=dict)
    profile: str = Field(description="the profile the pipeline reads its stage facts from (denoise steps, period)")
    uri: str
    actions: int = Field(ge=1)
    execute: str = "measured"
    seed: int = 0
    log: str = Field(description="the run's JSON Lines log")
    result: Optional[str] = Field(None, description="where the measured metrics go (JSON)")
    faults: list[str] = Field(default_factory=list)
    reply_timeout_ms: float = Field(10_000.0, gt=0)
    warmup_steps: int = Field(5, ge=0, description="untimed env.steps before the run")
    cores: Optional[list[int]] = Field(None, description="CPU cores to pin this process to")
    wait_for_go: bool = Field(
        False,
        description="once connected, print 'ready' and start the run at a line on stdin: the robots of a fleet "
        "start together (`vlatime.validate.fleet`)",
    )


#: The connections each server protocol (`Pipeline.protocol`) needs: lerobot's
#: client posts observations and long-polls for actions at once.
LINKS = {"chunk": ("main",), "stream": ("main",), "mailbox": ("post", "get")}


def run_client(spec: ClientSpec, ready: Optional[Callable[[], None]] = None) -> dict:
    """Run `spec` for real; returns {"metrics", "wall_ms", "faults", ...} and writes the log.
    `ready` is called once the connections are open, and the run starts when it returns."""
    from vlatime.components.lift import LiftExecution

    profile = load_profile(spec.profile)
    cls = pipeline_class(spec.pipeline)
    params = resolve_params(spec.pipeline, spec.params)
    execution = resolve_execution(spec.execute, profile, params)
    faults = faults_mod.Faults(faults_mod.parse(spec.faults))
    lift = LiftExecution(seed=spec.seed)
    for _ in range(spec.warmup_steps):
        lift.step(np.zeros(lift.action_dim))
    env = LiveEnvironment()
    header = {"spec": spec.model_dump(), "params": params.model_dump(), "execution": execution.model_dump()}
    log = LiveLog(env, spec.log, header)
    world = LiveWorld(
        profile, lift, spec.uri, spec.actions, log, execution.mode, execution.period_ms, seed=spec.seed, faults=faults
    )
    world.server.reply_timeout_ms = spec.reply_timeout_ms
    log.robot = world.robot
    try:
        world.server.open(LINKS[cls.protocol])
        if ready is not None:
            ready()
        env.t0_ns = time.monotonic_ns()  # the run starts now, with its first observation
        log.write({"kind": "start", "t0_ns": env.t0_ns, "server": world.server.metadata})
        faults.arm(world)
        cls(world, params).start()
        env.process(world.robot.run())
        env.run(until=world.robot.done)
    finally:
        world.server.close()
        lift.close()
    return _measure(world, log, spec)


def _measure(world: LiveWorld, log: LiveLog, spec: ClientSpec) -> dict:
    run = log.run()
    metrics = run.metrics()
    out = {
        "pipeline": spec.pipeline,
        "params": spec.params,
        "execute": spec.execute,
        "metrics": asdict(metrics),
        "faults": [f["what"] for f in run.faults],
        "log": spec.log,
    }
    log.close(actions=world.robot.executed, metrics=out["metrics"])
    return out


def _wait_for_go() -> None:
    print("ready", flush=True)
    sys.stdin.readline()


def main(argv: list[str]) -> int:
    spec = ClientSpec.model_validate_json(Path(argv[0]).read_text(encoding="utf-8"))
    if spec.cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, spec.cores)
    out = run_client(spec, _wait_for_go if spec.wait_for_go else None)
    if spec.result:
        write_text(spec.result, json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover - the process vlatime validate starts
    sys.exit(main(sys.argv[1:]))
