"""`vlatime profile`: time real policy components and write a measured profile.

`request` checks what to profile, `measure` builds the policy (and the
simulator with `env=lift`), times each requested stage (`stages`, timed as
`timing` says) and returns the profile, every stage with a fitted
distribution and its raw samples beside it; `run` also writes it.

torch, transformers and robosuite are imported only when a profile is built,
never when this module is imported.
"""

from __future__ import annotations

import datetime as _dt
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from vlatime import __version__
from vlatime.checks import one_of, require, whole_number
from vlatime.components.policies.presets import MODELS, PRESET_NAMES, PolicySpec, spec
from vlatime.dtypes import pick_dtype
from vlatime.errors import VlatimeError
from vlatime.profile.batched import curves, parse_batch, samples, time_batches
from vlatime.profile.distributions import Constant, fit
from vlatime.profile.machine import accelerator, cpu_model, cuda_available, load_average, versions
from vlatime.profile.notes import (
    BATCH_NOTE,
    EXECUTE_LIFT_NOTE,
    EXECUTE_NONE_NOTE,
    OBSERVE_FIXED_NOTE,
    OBSERVE_RENDER_NOTE,
    PREDICTOR_NOTE,
    TRANSPORT_MEASURED_NOTE,
    TRANSPORT_NOTE,
)
from vlatime.profile.progress import StageBars
from vlatime.profile.schema import STAGES, Hardware, Measured, Model, Profile, Stages
from vlatime.profile.stages import Bench, time_stages
from vlatime.profile.timing import StageTiming, Timer, cv

DEVICES = ("auto", "cpu", "cuda")
DTYPE_NAMES = ("auto", "bf16", "fp32")
ENVS = ("lift", "none")
CAMERAS = ("render", "fixed")
FORMATS = ("table", "json")

MEASURED_STAGES = (
    "observe",
    "observe_vision",
    "expert_step",
    "expert_step_chunk",
    "guided_step",
    "predictor",
    "execute",
    "transport",
)
"""Stages the profiler can time. `denoise_steps` is a count taken from the
model's configuration. `transport` needs openpi-client (the `transport` extra)."""

CONTROL_PERIOD_MS = 1000.0 / 20
"""One action's duration without a simulator: a 20 Hz robot's control period."""


@dataclass(frozen=True)
class ProfileRequest:
    """What to profile, validated: build it with `request(...)`."""

    model: str
    preset: str = "full"
    device: str = "cpu"
    dtype: str = "bf16"
    #: Why the profile runs in `dtype` (`machine.pick_dtype`).
    dtype_reason: Optional[str] = None
    samples: int = 10
    warmup: int = 2
    threads: Optional[int] = None
    stages: tuple[str, ...] = MEASURED_STAGES
    env: str = "none"
    out: Optional[Path] = None
    seed: int = 0
    cameras: str = "render"
    batch: tuple[int, ...] = ()  # sizes to time each model stage's batch at (`profile.batched`)

    @property
    def output_path(self) -> Path:
        return self.out if self.out is not None else Path("profiles") / f"{self.model}-{self.preset}-{self.device}.json"


# -- validation -------------------------------------------------------------------------


def _chosen_stages(stages: Optional[str | Sequence[str]]) -> tuple[str, ...]:
    """The requested stages in timing order; by default all, transport where openpi-client is installed."""
    from vlatime.transport.loopback import openpi_client_available

    if stages is None:
        return tuple(st for st in MEASURED_STAGES if st != "transport" or openpi_client_available())
    names = [s.strip() for s in (stages.split(",") if isinstance(stages, str) else stages) if s.strip()]
    if not names:
        raise VlatimeError("--stages is empty")
    for s in names:
        if s == "denoise_steps":
            raise VlatimeError("stage 'denoise_steps' is not timed: it is a count from the model's configuration")
        one_of("stage", s, MEASURED_STAGES)
    if "transport" in names and not openpi_client_available():
        raise VlatimeError(
            "stage 'transport' needs openpi-client; install the 'transport' extra: pip install 'vlatime[transport]'"
        )
    chosen = tuple(s for s in MEASURED_STAGES if s in names)
    # The profile format needs both; say so before minutes of measuring.
    missing = [
        k
        for k in ("observe", "expert_step")
        if k not in chosen and not (k == "expert_step" and "expert_step_chunk" in chosen)
    ]
    if missing:
        raise VlatimeError(
            f"--stages must include {' and '.join(missing)} (a profile needs {'them' if len(missing) > 1 else 'it'})"
        )
    return chosen


def _resolve_device(device: str) -> str:
    if device == "auto":
        return "cuda" if cuda_available() else "cpu"
    if device == "cuda" and not cuda_available():
        raise VlatimeError("--device cuda, but torch sees no CUDA GPU here (use --device cpu or auto)")
    return device


def request(
    model: str,
    preset: str = "full",
    device: str = "auto",
    dtype: str = "auto",
    samples: int | str = 10,
    warmup: int | str = 2,
    threads: int | str | None = None,
    stages: Optional[str | Sequence[str]] = None,
    env: str = "none",
    out: Optional[str | os.PathLike] = None,
    seed: int = 0,
    cameras: str = "render",
    batch=None,
) -> ProfileRequest:
    """Check every option and resolve `device=auto` and `dtype=auto`; raises `VlatimeError` on bad input.

    Counts may be given as text (as the CLI does): a non-number is bad input too.
    """
    one_of("model", model, MODELS)
    one_of("preset", preset, PRESET_NAMES)
    one_of("device", device, DEVICES)
    one_of("dtype", dtype, DTYPE_NAMES)
    one_of("env", env, ENVS)
    one_of("cameras", cameras, CAMERAS)
    samples, warmup = whole_number("--samples", samples), whole_number("--warmup", warmup)
    threads = whole_number("--threads", threads)
    if samples < 1:
        raise VlatimeError(f"--samples must be at least 1, got {samples}")
    if warmup < 0:
        raise VlatimeError(f"--warmup must be at least 0, got {warmup}")
    if threads is not None and threads < 1:
        raise VlatimeError(f"--threads must be at least 1, got {threads}")
    chosen = _chosen_stages(stages)
    sizes = parse_batch(batch)  # `--batch` sizes (text or ints)
    require("torch", "profile")
    require("transformers", "profile")
    if env == "lift":
        require("robosuite", "env")
        require("mujoco", "env")
    device = _resolve_device(device)
    dtype, dtype_reason = pick_dtype(device, dtype)
    return ProfileRequest(
        model=model,
        preset=preset,
        device=device,
        dtype=dtype,
        dtype_reason=dtype_reason,
        samples=samples,
        warmup=warmup,
        threads=threads,
        stages=chosen,
        env=env,
        out=Path(out) if out is not None else None,
        seed=seed,
        cameras=cameras,
        batch=sizes,
    )


# -- the run ------------------------------------------------------------------------------


def _policy(req: ProfileRequest, policy, notes: list[str]):
    """The policy to time: `policy` if given (it must match the request), else a fresh build."""
    from vlatime.components import build

    if policy is None:
        t0 = time.perf_counter()
        policy = build(req.model, req.preset, req.device, req.dtype, seed=req.seed)
        notes.append(f"Built from configuration with random weights in {time.perf_counter() - t0:.1f} s.")
    elif policy.spec != spec(req.model, req.preset):
        raise ValueError(f"the given policy is {policy.spec.model} {policy.spec.preset}, not {req.model} {req.preset}")
    notes.append(policy.profile_note)
    return policy


def _timed_stages(req: ProfileRequest, policy, bar: StageBars, notes: list[str]) -> tuple[dict, dict, float]:
    """Every requested stage's timing, each batch stage's at every `--batch` size, and the
    control period (the simulator's, or 20 Hz)."""
    sim = None
    if req.env == "lift":
        from vlatime.components.lift import LiftExecution

        bar.note("starting robosuite Lift (Panda, OSC_POSE, 20 Hz)")
        sim = LiftExecution(seed=req.seed)
    try:
        bench = Bench(
            policy,
            sim,
            Timer(req.device),
            req.samples,
            req.warmup,
            req.seed,
            base=policy.example_observation(seed=req.seed, frame_size=224),
            progress=bar.stage,
            render=req.cameras == "render",
        )
        timings = time_stages(bench, req.stages)
        batches = time_batches(bench, req.stages, req.batch) if req.batch else {}
    finally:
        if sim is not None:
            sim.close()
    if sim is not None:
        notes.append(EXECUTE_LIFT_NOTE.format(renderer=sim.renderer))
        notes.append(
            OBSERVE_RENDER_NOTE.format(renderer=sim.renderer) if req.cameras == "render" else OBSERVE_FIXED_NOTE
        )
    else:
        notes.append(EXECUTE_NONE_NOTE)
    notes.append(TRANSPORT_MEASURED_NOTE.format(chunk=policy.spec.chunk) if "transport" in timings else TRANSPORT_NOTE)
    if "predictor" in timings or "observe_vision" in timings:
        notes.append(PREDICTOR_NOTE)
    if batches:
        notes.append(BATCH_NOTE.format(sizes=",".join(map(str, req.batch))))
    return timings, batches, sim.control_period_ms if sim is not None else CONTROL_PERIOD_MS


def _machine_notes(timings: dict[str, StageTiming], threads: int, load_before: Optional[float]) -> list[str]:
    """How busy the cores were while timing, and whether other processes were there."""
    share = ", ".join(f"{k} {v.cpu_per_wall:.2f}" for k, v in timings.items())
    notes = [f"CPU cores kept busy while timing (process CPU-s / wall-s, {threads} threads): {share}."]
    load_after = load_average()
    if load_before is not None and load_after is not None:
        # Other processes on the same cores slow every stage; this says whether they were there.
        notes.append(
            f"1-min load average {load_before:.2f} before and {load_after:.2f} after the run ({os.cpu_count()} CPUs)."
        )
    return notes


def measure(req: ProfileRequest, progress: bool = True, policy=None) -> Profile:
    """Build the policy (and the simulator if `env=lift`), time each requested stage, return the profile.

    `policy` reuses an already built policy of the requested model and preset
    (benchmarks compare the profiler with other timing loops on the very same
    weights); its build time is then not in the notes.
    """
    import torch

    if req.threads is not None:
        torch.set_num_threads(req.threads)
    notes: list[str] = []
    load_before = load_average()
    with StageBars(progress) as bar:
        why = f"; {req.dtype_reason}" if req.dtype_reason else ""
        bar.note(f"building {req.model} {req.preset} ({req.dtype}, {req.device}{why}) with random weights")
        policy = _policy(req, policy, notes)
        timings, batches, control_period_ms = _timed_stages(req, policy, bar, notes)
        notes += _machine_notes(timings, torch.get_num_threads(), load_before)
    return _profile(req, timings, control_period_ms, notes, batches)


def _tokens(s: PolicySpec) -> dict[str, int]:
    return {
        "images": s.images,
        "image": s.vision.tokens,
        "text": s.text_tokens,
        "state": s.state_tokens,
        "prefix": s.prefix_tokens,
        "chunk": s.chunk,
        "afm": 1,
        "action_dim": s.action_dim,
    }


def _profile(req: ProfileRequest, timings: dict, control_period_ms: float, notes: list[str], batches=None) -> Profile:
    import torch

    from vlatime.components import describe

    s = spec(req.model, req.preset)
    desc = describe(req.model, req.preset)
    return Profile(
        name=f"{req.model}-{req.preset}-{req.device}",
        model=Model(
            name=req.model, preset=req.preset, params=desc["params"], tokens=_tokens(s), components=desc["components"]
        ),
        hardware=Hardware(
            accelerator=accelerator(req.device),
            device=req.device,
            cpu=cpu_model(),
            threads=torch.get_num_threads(),
            dtype=req.dtype,
            dtype_reason=req.dtype_reason,
        ),
        source=Measured(
            date=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            vlatime_version=__version__,
            versions=versions(),
            samples=req.samples,
            warmup=req.warmup,
            notes=" ".join(notes),
        ),
        stages=_stages(s.denoise_steps, timings, control_period_ms).model_copy(update={"batch": curves(batches or {})}),
        control_period_ms=control_period_ms,
        raw_samples=samples(timings, batches or {}),
        warmup_samples=samples(timings, batches or {}, "warmup_ms"),
    )


def _stages(denoise_steps: int, timings: dict[str, StageTiming], control_period_ms: float) -> Stages:
    def dist(name: str):
        return fit(timings[name].samples_ms) if name in timings else None

    observe, expert = dist("observe"), dist("expert_step")
    chunk = dist("expert_step_chunk")
    missing = [k for k, d in (("observe", observe), ("expert_step", expert or chunk)) if d is None]
    if missing:
        raise VlatimeError(
            f"a profile needs {' and '.join(missing)}: include {'them' if len(missing) > 1 else 'it'} in --stages"
        )
    return Stages(
        observe=observe,
        expert_step=expert if expert is not None else chunk,
        expert_step_chunk=chunk,
        denoise_steps=denoise_steps,
        execute=dist("execute") or Constant(value_ms=control_period_ms),
        predictor=dist("predictor") or Constant(value_ms=0.0),
        transport=dist("transport") or Constant(value_ms=0.0),
        guided_step=dist("guided_step"),
        observe_vision=dist("observe_vision"),
    )


def summary(profile: Profile) -> list[dict]:
    """Per stage: n, median, p90, CV, first warm-up and warm-up median, all in ms."""
    rows = []
    for name, xs in profile.raw_samples.items():
        x = np.asarray(xs, dtype=float)
        w = profile.warmup_samples.get(name, [])
        # Raw samples may hold extras beside the stages (execute_with_cameras), which have no fit.
        fitted = getattr(profile.stages, name) if name in STAGES else None
        rows.append(
            {
                "stage": name,
                "n": int(x.size),
                "median_ms": float(np.median(x)),
                "p90_ms": float(np.percentile(x, 90)),
                "cv": cv(x),
                "first_warmup_ms": float(w[0]) if w else None,
                "warmup_median_ms": float(np.median(w)) if w else None,
                "fit": fitted.describe() if fitted is not None else None,
            }
        )
    return rows


def run(req: ProfileRequest, progress: bool = True) -> tuple[Profile, Path]:
    """Measure and write the profile atomically; returns it and where it went."""
    profile = measure(req, progress=progress)
    path = profile.save(req.output_path)
    return profile, path


def counts(model: str, preset: str = "full") -> dict:
    """Parameter and token counts of `model` at `preset` (`components.describe`), names checked first."""
    from vlatime.components import describe as count

    one_of("model", model, MODELS)
    one_of("preset", preset, PRESET_NAMES)
    require("torch", "profile")
    require("transformers", "profile")
    return count(model, preset)
