"""A profile measured the way deployments run: through the serving stack, in the pipeline's message pattern.

`vlatime profile` times each model stage alone, in one process, with nothing
around it. A deployment pays more than that, and every extra is systematic
(benchmarks/halt_anatomy.py names each): the client's capture and send, the
server's decoding and the building of the model's inputs, the hand-off from the
prefix pass to the generation, the building and sending of each reply frame
(on the server's own core, while the next step runs, when it streams), the
control loop around every env.step, and the model's own actions in env.step.

A served profile measures them where they happen: a real run of each message
pattern the validated pipelines speak (`PATTERN_RUNS`: one reply per chunk, or
one streamed frame per action), the robot client on the robot's cores stepping
robosuite with the model's actions, the server on its own. Its stages are those
runs' durations read by the replay's own rules (`vlatime.runtime.convert`), as
empirical distributions, so the profile, the simulator and the replay mean one
thing by each stage. A stage no pattern run measures (an RTC guided step, the
saliency predictor) keeps the in-process profile's value, and the notes say so.
The run's actions are told apart by the robot's idle time before each step
(`split_execute`): `execute` holds the warm ones and `execute_cold` the ones
after an idle gap, where the run had enough of each.

A pipeline is then predicted from the profile of its own pattern (`pattern_of`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Iterable, Optional

from vlatime.errors import VlatimeError
from vlatime.profile.distributions import Empirical
from vlatime.profile.schema import COLD_IDLE_MS, Profile, load_profile
from vlatime.runtime import logs
from vlatime.runtime.convert import to_run
from vlatime.validate.realrun import PATTERN_RUN_PREFIX, real_run

#: The stages a pattern run measures, and so replaces in the served profile.
SERVED_STAGES = (
    "observe",
    "expert_step",
    "expert_step_chunk",
    "guided_step",
    "transport",
    "reply_transport",
    "execute",
    "send",
)
#: The fewest actions of each kind (warm, cold) a served profile splits `execute` on:
#: with fewer, one `execute` holds every action, as before the split existed.
MIN_SPLIT_SAMPLES = 5


def patterns(names: Iterable[str]) -> list[str]:
    """The message patterns pipelines `names` speak, in `PATTERN_RUNS`' order."""
    from vlatime.simulate.pipelines import PATTERN_RUNS, pattern_of

    wanted = {pattern_of(n) for n in names}
    return [p for p in PATTERN_RUNS if p in wanted]


def from_runs(base: Profile, pattern: str, run_logs: list[Path]) -> Profile:
    """`base` with every stage the runs in `run_logs` measured replaced by their samples."""
    samples: dict[str, list[float]] = {}
    idle: list[float] = []
    for log in run_logs:
        run = to_run(logs.read(log))
        for name, xs in run.durations.items():
            if name in SERVED_STAGES:
                samples.setdefault(name, []).extend(max(0.0, x) for x in xs)
        idle.extend(run.idle_before if "execute" in run.durations else [])
    split = split_execute(samples.get("execute", []), idle)
    if split is not None:
        samples["execute"], samples["execute_cold"] = split
    if "observe" not in samples:
        raise VlatimeError(f"the {pattern} pattern's run measured no observe: no served profile")
    st = base.stages
    update = {k: Empirical(samples_ms=v) for k, v in samples.items()}
    if "expert_step" not in update and "expert_step_chunk" in update and st.expert_step_chunk is None:
        update["expert_step"] = update["expert_step_chunk"]
    kept = [
        k
        for k in ("expert_step", "expert_step_chunk", "guided_step", "predictor", "observe_vision")
        if getattr(st, k) is not None and k not in update
    ]
    note = (
        f"Served profile ({pattern} pattern): {', '.join(sorted(update))} measured through the serving stack by "
        f"{len(run_logs)} real run(s) of {sum(len(v) for v in samples.values())} samples, read by the replay's rules"
        + (f"; {', '.join(kept)} from the in-process profile" if kept else "")
        + "."
    )
    return base.model_copy(
        update={
            "name": f"{base.name} (served, {pattern})",
            # a base's cold steps go with its execute: the runs' execute is every action where unsplit
            "stages": st.model_copy(update={"execute_cold": None, **update} if "execute" in update else update),
            "raw_samples": samples,
            "warmup_samples": {},
            "source": base.source.model_copy(update={"notes": f"{note} {base.source.notes}"}),
        }
    )


def split_execute(execute: list[float], idle: list[float]) -> Optional[tuple[list[float], list[float]]]:
    """The actions' execute times as (warm, cold): cold where the robot idled `COLD_IDLE_MS`
    or more before the step (`LiveRun.idle_before`, the first step of a run is cold). None
    where either has fewer than `MIN_SPLIT_SAMPLES` or an idle time is unknown."""
    if len(idle) != len(execute) or any(math.isnan(g) for g in idle):
        return None
    warm = [x for x, g in zip(execute, idle) if g < COLD_IDLE_MS]
    cold = [x for x, g in zip(execute, idle) if g >= COLD_IDLE_MS]
    if min(len(warm), len(cold)) < MIN_SPLIT_SAMPLES:
        return None
    return warm, cold


def measure(
    base_path: Path,
    uri: str,
    folder: Path,
    runs: dict[str, tuple[str, dict]],
    args: dict,
    progress: Optional[Callable] = None,
) -> dict[str, Path]:
    """Run each pattern's pipeline in `runs` ({pattern: (pipeline, params)}, params fitted to
    the served model's chunk) for real into `folder/runs/profile-<pattern>`, write
    `folder/profile-served-<pattern>.json`; returns the path of each pattern's profile."""
    base = load_profile(base_path)
    out: dict[str, Path] = {}
    args = {**args, "faults": ()}  # a profile measures the stages, never an injected fault
    for pattern, (name, params) in runs.items():
        if progress:
            progress(f"profiling the {pattern} pattern through the server ({name})")
        # Back to back: an action's cost to the robot, control loop included, whatever the runs' pacing.
        run, why = real_run(
            folder / "runs" / f"{PATTERN_RUN_PREFIX}{pattern}", name, params, uri, base_path, args, "measured"
        )
        if run is None:
            raise VlatimeError(f"measuring the served profile ({pattern} pattern) failed: {why}")
        out[pattern] = from_runs(base, pattern, [run.log]).save(folder / f"profile-served-{pattern}.json")
    return out
