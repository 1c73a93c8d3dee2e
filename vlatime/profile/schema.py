"""The profile: what one policy on one machine costs, stage by stage.

A profile file is JSON, versioned by `schema_version` and validated here. It
says which model and hardware it describes, where its numbers come from
(`measured` by `vlatime profile`, or `derived` from a cited source), and holds
one latency distribution per stage. Measured profiles also carry the raw
samples and the warm-up timings they were fitted from.

Loading is the boundary: every check happens here, and the rest of vlatime
trusts a `Profile` object.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from vlatime.atomic import write_text
from vlatime.checks import regular_file
from vlatime.errors import VlatimeError, first_error
from vlatime.profile import batch
from vlatime.profile.batch import BATCH_STAGES, MAX_BATCH
from vlatime.profile.distributions import Constant, Distribution

SCHEMA_VERSION = 1

PROFILES_DIR = Path(__file__).resolve().parents[1] / "data"
DEFAULT_PROFILE_NAME = "paper-a800-pi05.json"

STAGES = (
    "observe",
    "expert_step",
    "expert_step_chunk",
    "execute",
    "predictor",
    "transport",
    "guided_step",
    "observe_vision",
    "reply_transport",
    "execute_cold",
    "send",
)
"""Latency stages a profile can hold (`denoise_steps` is a count, kept beside them)."""

ROBOT_STAGES = ("execute_cold", "send")
"""The robot's stages beyond `execute` (see `Stages.robot_stages`)."""

COLD_IDLE_MS = 1.0
"""A step is cold when the robot's core idled at least this long (ms) before it
began: the modelling rule behind `execute_cold` (benchmarks/shared_core_ab.py
measures what an idle gap before an env.step costs it)."""

BatchSize = Annotated[int, Field(ge=1, le=MAX_BATCH)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", defer_build=True)


class Model(_Strict):
    """The policy the profile describes."""

    name: str = Field(description="policy family, e.g. 'pi05' or 'smolvla'")
    preset: str = Field("full", description="'full' (real sizes), 'small' or 'tiny'")
    params: Optional[int] = Field(None, ge=0, description="parameter count")
    tokens: dict[str, int] = Field(default_factory=dict, description="token counts per input")
    components: dict[str, Any] = Field(default_factory=dict, description="per-component params and tokens")


class Hardware(_Strict):
    """Where the numbers were (or would be) measured."""

    accelerator: str = Field(description="device name, e.g. 'NVIDIA A800-SXM4-80GB' or the CPU model")
    device: str = Field("cuda", description="'cpu' or 'cuda'")
    cpu: Optional[str] = None
    threads: Optional[int] = Field(None, ge=1)
    dtype: Optional[str] = None
    dtype_reason: Optional[str] = Field(None, description="why the policy ran in this dtype (`--dtype auto`'s choice)")


class Measured(_Strict):
    """Numbers timed by `vlatime profile` on real components."""

    kind: Literal["measured"] = "measured"
    date: str
    vlatime_version: str
    versions: dict[str, Optional[str]] = Field(default_factory=dict, description="torch, transformers, robosuite, ...")
    samples: int = Field(ge=1, description="timed samples per stage")
    warmup: int = Field(ge=0, description="untimed warm-up runs per stage")
    notes: Optional[str] = None


class Derived(_Strict):
    """Numbers taken from a publication or computed from one, not measured by us."""

    kind: Literal["derived"] = "derived"
    citation: str = Field(min_length=1)
    notes: Optional[str] = None


Source = Annotated[Union[Measured, Derived], Field(discriminator="kind")]


class Stages(_Strict):
    """One latency distribution per stage, in milliseconds.

    - observe: camera capture + preprocessing + the VLM prefix pass (fills the KV cache).
    - expert_step: one action-expert forward; AFM pays one per action.
    - expert_step_chunk: one Euler step over a whole chunk (defaults to expert_step).
    - denoise_steps: Euler steps per chunk (a count).
    - execute: one action on the robot, or one simulator step; where
      `execute_cold` is given, one whose step follows another with no idle gap (warm).
    - execute_cold: one action whose step starts after the robot (its core)
      idled at least `COLD_IDLE_MS`: a core that idled runs the next step slower
      (caches, frequency), so a robot that halts pays more on its first action
      after the halt. Without it every action takes `execute`.
    - predictor: one saliency-predictor call (AEO): the predictor's own network,
      which reads the first image's vision embedding that observe computes anyway.
    - transport: one-way latency of one message between robot and server (of a
      request, robot to server, where `reply_transport` is given).
    - reply_transport: one-way latency of a reply, server to robot (a chunk, a
      streamed action, a notice); without it replies take `transport`. A request
      carries camera frames and a reply a few actions, and the serving stack
      spends apart on each (a served profile measures both, `vlatime.validate.served`).
    - send: the robot's own time to capture one observation and send its request
      (building the payload, encoding it, writing it to the socket): the control
      thread that steps the robot does it, so it delays the robot's next step
      (a request's `transport` runs from the capture as well, and includes it).
      Without it a request costs the robot nothing.
    - guided_step: one RTC guided denoising step (forward + vector-Jacobian product).
    - observe_vision: the vision share of observe (preprocessing and the vision
      encoder over every image, before the language model). An early observation
      that the saliency predictor declines has spent this and the predictor.
    """

    observe: Distribution
    expert_step: Distribution
    expert_step_chunk: Optional[Distribution] = None
    denoise_steps: int = Field(ge=1)
    execute: Distribution
    predictor: Distribution = Field(default_factory=lambda: Constant(value_ms=0.0))
    transport: Distribution = Field(default_factory=lambda: Constant(value_ms=0.0))
    guided_step: Optional[Distribution] = None
    observe_vision: Optional[Distribution] = None
    reply_transport: Optional[Distribution] = None
    execute_cold: Optional[Distribution] = None
    send: Optional[Distribution] = None
    batch: dict[Literal[BATCH_STAGES], dict[BatchSize, Distribution]] = Field(
        default_factory=dict,
        description="per model stage, its latency for a batch of B passes at each measured B "
        "(`vlatime.profile.batch`); optional",
    )

    def reply(self) -> Distribution:
        """A reply's transport: `reply_transport`, else `transport`."""
        return self.reply_transport if self.reply_transport is not None else self.transport

    def robot_stages(self) -> list[str]:
        """The robot's own stages beyond one `execute` that this profile holds
        (`execute_cold`, `send`): the closed forms and the vector engine know
        a robot that only executes."""
        return [k for k in ROBOT_STAGES if getattr(self, k) is not None]

    def chunk_step(self) -> Distribution:
        return self.expert_step_chunk if self.expert_step_chunk is not None else self.expert_step

    def deterministic(self) -> Stages:
        """The same stages with every distribution replaced by its mean."""
        upd: dict[str, Any] = {}
        for name in STAGES:
            d = getattr(self, name)
            if d is not None:
                upd[name] = Constant(value_ms=d.mean())
        upd["batch"] = {k: {b: Constant(value_ms=d.mean()) for b, d in c.items()} for k, c in self.batch.items()}
        return self.model_copy(update=upd)


class Profile(_Strict):
    """A versioned, validated stage-latency profile."""

    schema_version: Literal[1] = SCHEMA_VERSION
    name: str
    model: Model
    hardware: Hardware
    source: Source
    stages: Stages
    accelerator_concurrent: bool = Field(
        False,
        description="true if observe, generate and predictor may run on the accelerator at once "
        "(e.g. separate CUDA streams); false serialises them",
    )
    control_period_ms: Optional[float] = Field(
        None, gt=0, description="the robot's control period (1 / control_freq), if known"
    )
    raw_samples: dict[str, list[float]] = Field(default_factory=dict, description="measured samples per stage, ms")
    warmup_samples: dict[str, list[float]] = Field(default_factory=dict, description="warm-up timings per stage, ms")

    def deterministic(self) -> Profile:
        return self.model_copy(update={"stages": self.stages.deterministic()})

    def batch_cost(self, stage: str, B: int) -> Distribution:
        """The latency of one pass of `stage` over a batch of `B` (`vlatime.profile.batch`):
        interpolated between the sizes measured, never beyond the largest."""
        return batch.batch_cost(self, stage, B)

    def to_json(self) -> str:
        # a profile without batch curves or a cold step is written as before they existed
        skip = {"batch"} if not self.stages.batch else set()
        if self.stages.execute_cold is None:
            skip.add("execute_cold")
        return self.model_dump_json(indent=2, exclude_none=False, exclude={"stages": skip} if skip else None) + "\n"

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically (temporary file, then rename)."""
        return write_text(path, self.to_json())


def parse_profile(data: Any, where: str = "<profile>") -> Profile:
    try:
        return Profile.model_validate(data)
    except ValidationError as e:
        path, msg = first_error(e)
        raise VlatimeError(f"{where}: invalid profile: {path or '(top level)'}: {msg}") from None


def load_profile(path: str | os.PathLike | None = None) -> Profile:
    """Load and validate a profile file; `None` loads the shipped default.

    Every failure (missing file, broken JSON, a bad field) raises `VlatimeError`
    whose message names the file and, for a bad field, its dotted path.
    """
    p = default_profile_path() if path is None else regular_file(path, "read the profile")
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise VlatimeError(f"{p}: profile not found") from None
    except IsADirectoryError:
        raise VlatimeError(f"{p}: is a folder, not a profile file") from None
    except UnicodeDecodeError as e:
        raise VlatimeError(f"{p}: not a profile: byte {e.start} is not UTF-8 text") from None
    except OSError as e:
        raise VlatimeError(f"{p}: cannot read profile: {e.strerror or e}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise VlatimeError(f"{p}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None
    if isinstance(data, dict) and "schema_version" in data and data["schema_version"] != SCHEMA_VERSION:
        raise VlatimeError(
            f"{p}: schema_version {data['schema_version']!r} is not supported (this vlatime reads {SCHEMA_VERSION})"
        )
    return parse_profile(data, str(p))


def default_profile_path() -> Path:
    """The shipped default: pi0.5 on an A800, derived from the StreamingVLA appendix.

    `profiles/` in a source checkout holds the same file; the package keeps a copy
    so an installed vlatime finds it too.
    """
    return PROFILES_DIR / DEFAULT_PROFILE_NAME
