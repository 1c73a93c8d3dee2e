"""`static:B:TIMEOUT_MS`: a batch of up to B passes of one kind, or what has waited TIMEOUT_MS.

The request batcher of a serving system (Triton's dynamic batcher with
`max_batch_size` and `max_queue_delay`): passes of one kind wait until B of
them are there or the oldest has waited the timeout, whichever comes first,
and then run together once the accelerator is free. The batch runs to its
end in lockstep: every iteration runs one piece of each member still going
(a member with fewer pieces leaves when it is done), and nothing joins it
on the way; whatever arrives meanwhile waits for the next batch. With
several kinds due, the one whose oldest pass came first goes first.

`static:1:0` is `fifo` with the iterations made separate.
"""

from __future__ import annotations

from typing import Optional

from vlatime.fleet.schedulers.base import Batch, Scheduler


class Static(Scheduler):
    """Up to `size` passes of one kind, or a timeout (see the module docstring)."""

    name = "static"

    def __init__(self, env, cost, occupancy, size: int, timeout_ms: float) -> None:
        super().__init__(env, cost, occupancy)
        self.size = size
        self.timeout_ms = timeout_ms

    def _due_at(self, q) -> float:
        return q[0].arrived + self.timeout_ms

    def pick(self, now: float) -> Optional[Batch]:
        late = now + 1e-9 * max(1.0, abs(now))  # a timer lands within rounding of its deadline
        best = None
        for kind, q in self.waiting.items():
            if q and (len(q) >= self.size or self._due_at(q) <= late):
                if best is None or q[0].arrived < self.waiting[best][0].arrived:
                    best = kind
        if best is None:
            return None
        return Batch(best, self.take(best, self.size))

    def due(self, now: float) -> Optional[float]:
        times = [self._due_at(q) for q in self.waiting.values() if q]
        return min(times) if times else None
