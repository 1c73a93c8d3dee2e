"""The batching policies of a fleet's shared accelerator, one module each.

`base` is the hook every policy implements (`Scheduler`: `pick`, `due`,
`resume`); `fifo`, `static` and `continuous` are the policies. A `--batching`
value is read by `parse_batching`:

- `fifo`: one pass at a time, whole, in the order they asked (today's lane);
- `static:B:TIMEOUT_MS`: up to B passes of one kind, or what has waited
  TIMEOUT_MS, run to the end together;
- `continuous` or `continuous:B`: iteration-level batching by kind, up to B
  passes an iteration (default: every robot's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from vlatime.errors import VlatimeError
from vlatime.fleet.schedulers.base import Batch, Occupancy, Port, Scheduler
from vlatime.fleet.schedulers.continuous import Continuous
from vlatime.fleet.schedulers.fifo import Fifo
from vlatime.fleet.schedulers.static import Static
from vlatime.profile.schema import MAX_BATCH

POLICIES = {cls.name: cls for cls in (Fifo, Static, Continuous)}
#: The longest batching timeout: an hour. A longer one is a typo, and the clock would carry it.
MAX_TIMEOUT_MS = 3_600_000.0
SYNTAX = "fifo, static:B:TIMEOUT_MS or continuous[:B]"


@dataclass(frozen=True)
class Batching:
    """A batching policy and its settings, as `--batching` names it."""

    policy: str
    size: Optional[int] = None
    """The most passes a batch holds (static's B, continuous's cap; None: every robot's)."""
    timeout_ms: Optional[float] = None

    @property
    def label(self) -> str:
        """How `--batching` spells it: 'fifo', 'static:4:10', 'continuous'."""
        if self.policy == "static":
            return f"static:{self.size}:{self.timeout_ms:g}"
        if self.policy == "continuous" and self.size is not None:
            return f"continuous:{self.size}"
        return self.policy

    def largest(self, robots: int) -> int:
        """The largest batch it can form among `robots` robots (each asks for one pass of a kind at a time)."""
        if self.policy == "fifo":
            return 1
        return min(self.size or robots, robots)

    def make(self, env, cost, occupancy: Occupancy) -> Scheduler:
        """Its scheduler for one accelerator lane."""
        cls = POLICIES[self.policy]
        if self.policy == "static":
            return cls(env, cost, occupancy, self.size, self.timeout_ms)
        if self.policy == "continuous":
            return cls(env, cost, occupancy, self.size)
        return cls(env, cost, occupancy)


def _size(text: str, spec: str) -> int:
    try:
        b = int(text)
    except ValueError:
        raise VlatimeError(f"--batching {spec!r}: the batch size {text!r} is not a whole number") from None
    if not 1 <= b <= MAX_BATCH:
        raise VlatimeError(f"--batching {spec!r}: the batch size must be from 1 to {MAX_BATCH}, got {b}")
    return b


def _timeout(text: str, spec: str) -> float:
    try:
        t = float(text)
    except ValueError:
        raise VlatimeError(f"--batching {spec!r}: the timeout {text!r} is not a number of ms") from None
    if not math.isfinite(t) or t < 0 or t > MAX_TIMEOUT_MS:
        raise VlatimeError(f"--batching {spec!r}: the timeout must be from 0 to {MAX_TIMEOUT_MS:g} ms, got {text!r}")
    return t


def parse_batching(spec: str) -> Batching:
    """One `--batching` value (see the module docstring)."""
    name, *args = spec.strip().split(":")
    if name not in POLICIES:
        raise VlatimeError(f"unknown --batching {spec!r}; use {SYNTAX}")
    if name == "fifo" and args:
        raise VlatimeError(f"--batching {spec!r}: fifo takes no settings")
    if name == "static":
        if len(args) != 2:
            raise VlatimeError(f"--batching {spec!r}: static needs a batch size and a timeout, static:B:TIMEOUT_MS")
        return Batching("static", _size(args[0], spec), _timeout(args[1], spec))
    if name == "continuous":
        if len(args) > 1:
            raise VlatimeError(f"--batching {spec!r}: continuous takes at most a batch size, continuous:B")
        return Batching("continuous", _size(args[0], spec) if args else None)
    return Batching("fifo")


def parse_batchings(specs) -> list[Batching]:
    """Several `--batching` values (a list, each possibly comma-separated), in order, without repeats."""
    out: list[Batching] = []
    for spec in [specs] if isinstance(specs, str) else list(specs):
        for part in str(spec).split(","):
            if not part.strip():
                raise VlatimeError(f"--batching {spec!r}: empty policy; use {SYNTAX}")
            b = parse_batching(part)
            if b in out:
                raise VlatimeError(f"--batching {b.label!r} is given twice")
            out.append(b)
    if not out:
        raise VlatimeError(f"--batching needs a policy: {SYNTAX}")
    return out


__all__ = ["POLICIES", "Batch", "Batching", "Occupancy", "Port", "Scheduler", "parse_batching", "parse_batchings"]
