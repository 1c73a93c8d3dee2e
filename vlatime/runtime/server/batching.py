"""`vlatime serve --batching`: which policy batches the lane's pieces, as the fleet simulator spells it.

The three policies are the fleet simulator's (`vlatime.fleet.schedulers`),
run on the real model by `vlatime.runtime.server.batcher`:

- `fifo`: today's lane, one piece at a time, whole (`vlatime.runtime.server.lane`);
- `static:B:TIMEOUT_MS`: up to B passes of one kind, or what has waited
  TIMEOUT_MS, run to the end together;
- `continuous` or `continuous:B`: iteration-level batching by kind, up to B
  passes an iteration (default: every connection's).

`parse` reads the same syntax, with the same bounds and messages, as
`vlatime.fleet.schedulers.parse_batching` (a test holds the two together);
it is its own because `vlatime serve` checks its options before it pins the
process, and the fleet's module loads numpy, whose BLAS pool would then
ignore the pinning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from vlatime.errors import VlatimeError

POLICIES = ("fifo", "static", "continuous")
#: As `vlatime.profile.batch.MAX_BATCH`: the largest batch a size may name.
MAX_BATCH = 4096
#: As the fleet's: the longest batching timeout, an hour.
MAX_TIMEOUT_MS = 3_600_000.0
SYNTAX = "fifo, static:B:TIMEOUT_MS or continuous[:B]"


@dataclass(frozen=True)
class Batching:
    """A batching policy and its settings."""

    policy: str = "fifo"
    size: Optional[int] = None
    """The most passes a batch holds (static's B, continuous's cap; None: no cap)."""
    timeout_ms: Optional[float] = None

    @property
    def label(self) -> str:
        if self.policy == "static":
            return f"static:{self.size}:{self.timeout_ms:g}"
        if self.policy == "continuous" and self.size is not None:
            return f"continuous:{self.size}"
        return self.policy


FIFO = Batching()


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


def parse(spec) -> Batching:
    """One `--batching` value (see the module docstring); a `Batching` is taken as it is."""
    if isinstance(spec, Batching):
        return spec
    spec = str(spec)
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
    return FIFO
