"""`continuous[:B]`: iteration-level batching across robots, as LLM servers batch prefill and decode.

Orca's and vLLM's scheduling brought to a VLA server: the accelerator runs
one iteration at a time, and before each it takes every waiting pass of one
kind (up to B, default every robot's), so prefix passes batch with prefix
passes, expert steps with expert steps and chunk steps with chunk steps. A
pass with pieces left after an iteration goes back to the front of its
kind's queue: it joins the next iteration of its kind along with the
passes that arrived meanwhile, and no pass waits for another to finish.
Which kind runs next: the one whose oldest waiting piece has waited longest
(a piece has waited since its pass arrived, or since its previous piece
ended), so a prefix pass that arrives during a run of expert steps goes
next, as vLLM schedules a waiting prefill before the running decodes.
"""

from __future__ import annotations

from typing import Optional

from vlatime.fleet.schedulers.base import Batch, Scheduler


class Continuous(Scheduler):
    """Iteration-level batching by kind (see the module docstring)."""

    name = "continuous"

    def __init__(self, env, cost, occupancy, size: Optional[int] = None) -> None:
        super().__init__(env, cost, occupancy)
        self.size = size

    def pick(self, now: float) -> Optional[Batch]:
        best, age = None, 0.0
        for kind, q in self.waiting.items():
            if q:
                ready = min(p.ready for p in q)
                if best is None or ready < age:
                    best, age = kind, ready
        if best is None:
            return None
        q = self.waiting[best]
        return Batch(best, self.take(best, self.size or len(q)), 1)

    def resume(self, batch: Batch, left: list) -> None:
        self.put_back(batch.kind, left)
