"""What a fleet is: its robots (which pipeline, which control rate, when each starts) and its targets.

- `--robots`: fleet sizes, `4`, `1..16` or `1,2,4,8`;
- `--pipeline`: groups `NAME[:COUNT][@HZ]` separated by commas, dealt to the
  robots in order and over again: `afm+aeo:4,sync:2` is four afm+aeo robots,
  then two sync robots, then four afm+aeo again (a fleet of 8 is 6 afm+aeo
  and 2 sync); `sync@30` runs its robots at 30 Hz instead of `--control-hz`;
- `--stagger`: robot i starts at i x MS, or, with `random`, at a time drawn
  uniformly from its first control period;
- `--target`: `METRIC OP NUMBER` (`T_halt_ms<=50`), met by a fleet when every
  robot meets it (its mean over the seeds); `accelerator_utilisation` is the
  fleet's own.

Every bad value is a one-line `VlatimeError` naming it.
"""

from __future__ import annotations

import math
import operator
import re
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

from vlatime.errors import VlatimeError
from vlatime.fleet.seeds import stagger_rng
from vlatime.simulate.pipelines import PIPELINES
from vlatime.simulate.pipelines.base import BaseParams, Execution

#: The largest fleet: each robot is an engine of its own, and 16 is what teams ask about.
MAX_ROBOTS = 1024
#: The fastest control rate (Hz): a period under a tenth of a millisecond is no robot's.
MAX_HZ = 10_000.0
#: The latest start offset: an hour.
MAX_STAGGER_MS = 3_600_000.0

#: Per-robot metrics a target may name (checked on every robot) and the fleet's own.
ROBOT_METRICS = (
    "T_action_ms",
    "T_halt_ms",
    "halts_per_100_actions",
    "staleness_ms.mean",
    "staleness_ms.p95",
    "deadline_misses_per_100_actions",
    "queue_ms.mean",
    "queue_ms.p95",
    "accelerator_share",
)
FLEET_METRICS = ("accelerator_utilisation",)
OPERATORS = {"<=": operator.le, ">=": operator.ge, "==": operator.eq, "<": operator.lt, ">": operator.gt}
_TARGET = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(<=|>=|==|<|>)\s*(\S+)\s*$")


def parse_sizes(text: str) -> list[int]:
    """`--robots`: one size, `lo..hi` or a list, each from 1 to `MAX_ROBOTS`."""
    text = str(text).strip()
    if ".." in text:
        lo, _, hi = text.partition("..")
        a, b = _count(lo, text), _count(hi, text)
        if b < a:
            raise VlatimeError(f"--robots {text!r} is an empty range")
        return list(range(a, b + 1))
    sizes = [_count(part, text) for part in text.split(",")]
    if len(set(sizes)) != len(sizes):
        raise VlatimeError(f"--robots {text!r} repeats a size")
    return sizes


def _count(part: str, spec: str) -> int:
    part = part.strip()
    if not part.isdigit():
        raise VlatimeError(f"--robots {spec!r}: {part!r} is not a whole number of robots")
    n = int(part)
    if not 1 <= n <= MAX_ROBOTS:
        raise VlatimeError(f"--robots {spec!r}: a fleet has from 1 to {MAX_ROBOTS} robots, got {n}")
    return n


@dataclass(frozen=True)
class Group:
    """Robots of one pipeline: `count` of them each time the groups are dealt, at `control_hz` (None: the default)."""

    pipeline: str
    count: int = 1
    control_hz: Optional[float] = None


def check_hz(value: Any, what: str = "--control-hz") -> float:
    """A control rate in Hz: a number above 0 and at most `MAX_HZ`."""
    try:
        hz = float(value)
    except (TypeError, ValueError):
        raise VlatimeError(f"{what} must be a number of Hz, got {value!r}") from None
    if not math.isfinite(hz) or not 0 < hz <= MAX_HZ:
        raise VlatimeError(f"{what} must be above 0 and at most {MAX_HZ:g} Hz, got {value!r}")
    return hz


def parse_groups(text: str) -> list[Group]:
    """`--pipeline`: `NAME[:COUNT][@HZ]`, comma-separated (see the module docstring)."""
    groups = []
    for part in str(text).split(","):
        part = part.strip()
        spec, at, hz = part.partition("@")
        name, colon, count = spec.partition(":")
        name = name.strip()
        if not name:
            raise VlatimeError(f"--pipeline {text!r}: an empty pipeline name; give NAME[:COUNT][@HZ], ...")
        if name not in PIPELINES:
            raise VlatimeError(f"unknown pipeline {name!r}; valid: {', '.join(PIPELINES)}")
        n = 1
        if colon:
            if not count.strip().isdigit() or not 1 <= int(count) <= MAX_ROBOTS:
                raise VlatimeError(f"--pipeline {part!r}: the count must be from 1 to {MAX_ROBOTS}, got {count!r}")
            n = int(count)
        groups.append(Group(name, n, check_hz(hz, f"--pipeline {part!r}: the rate") if at else None))
    return groups


def deal(groups: Sequence[Group], robots: int) -> list[Group]:
    """The group of each of `robots` robots: the groups in order, counts and all, over and over."""
    pattern = [g for g in groups for _ in range(g.count)]
    return [pattern[i % len(pattern)] for i in range(robots)]


def parse_stagger(text: Any) -> Optional[float]:
    """`--stagger`: the offset between consecutive robots' starts in ms, or None for `random`."""
    text = str(text).strip()
    if text == "random":
        return None
    try:
        ms = float(text)
    except ValueError:
        raise VlatimeError(f"--stagger must be a number of ms or 'random', got {text!r}") from None
    if not math.isfinite(ms) or not 0 <= ms <= MAX_STAGGER_MS:
        raise VlatimeError(f"--stagger must be from 0 to {MAX_STAGGER_MS:g} ms (or 'random'), got {text!r}")
    return ms


def offsets(stagger: Optional[float], periods_ms: Sequence[float], seed: int) -> list[float]:
    """Each robot's start (ms): i x `stagger`, or (None) uniform in its first control period."""
    if stagger is not None:
        return [i * stagger for i in range(len(periods_ms))]
    u = stagger_rng(seed).random(len(periods_ms))
    return [float(x * p) for x, p in zip(u, periods_ms)]


@dataclass(frozen=True)
class Target:
    """`metric op bound`: a fleet meets it when every robot does (the fleet's own metrics: the fleet)."""

    metric: str
    op: str
    bound: float

    def __str__(self) -> str:
        return f"{self.metric}{self.op}{self.bound:g}"

    def holds(self, value: float) -> bool:
        return not math.isnan(value) and OPERATORS[self.op](value, self.bound)


def parse_target(text: str) -> Target:
    """`--target`: `METRIC OP NUMBER`, e.g. 'T_halt_ms<=50'."""
    m = _TARGET.match(str(text))
    if not m:
        raise VlatimeError(
            f"--target {text!r}: expected METRIC OP NUMBER, OP one of <=, <, >=, >, ==, e.g. T_halt_ms<=50"
        )
    metric, op, raw = m.groups()
    if metric not in ROBOT_METRICS + FLEET_METRICS:
        raise VlatimeError(
            f"--target {text!r}: unknown metric {metric!r}; valid: {', '.join(ROBOT_METRICS + FLEET_METRICS)}"
        )
    try:
        bound = float(raw)
    except ValueError:
        raise VlatimeError(f"--target {text!r}: {raw!r} is not a number") from None
    if not math.isfinite(bound):
        raise VlatimeError(f"--target {text!r}: the bound must be finite")
    return Target(metric, op, bound)


@dataclass(frozen=True)
class RobotPlan:
    """One robot of a fleet: its pipeline with checked parameters, control rate, start and execution mode."""

    index: int
    pipeline: str
    params: BaseParams
    control_hz: float
    offset_ms: float
    execution: Execution

    @property
    def period_ms(self) -> float:
        return 1000.0 / self.control_hz

    def same_as(self, other: RobotPlan) -> bool:
        """Whether the two run the same rules at the same rate (their starts may differ)."""
        return (self.pipeline, self.params, self.control_hz, self.execution) == (
            other.pipeline,
            other.params,
            other.control_hz,
            other.execution,
        )


def group_params(pipeline: str, params: Mapping[str, Any], period_ms: float) -> dict:
    """The overrides one group's pipeline takes: those of `params` it has, and its control period."""
    fields = PIPELINES[pipeline].Params.model_fields
    return {**{k: v for k, v in params.items() if k in fields}, "control_period_ms": period_ms}


def check_params(groups: Sequence[Group], params: Mapping[str, Any]) -> None:
    """Every `--set` key must be a parameter of some pipeline in the fleet."""
    for k in params:
        if not any(k in PIPELINES[g.pipeline].Params.model_fields for g in groups):
            raise VlatimeError(f"unknown parameter {k!r}: no pipeline of the fleet has it")
