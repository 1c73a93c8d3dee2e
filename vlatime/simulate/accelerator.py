"""The accelerator: FIFO lanes that observe, generate and the predictor hold.

By default one lane serves every stage, so they never run at the same time;
a profile with `accelerator_concurrent` gives each stage kind a lane of its
own (think CUDA streams), so different stages overlap but one kind never runs
twice at once. The accelerator keeps its busy time (any stage running) as the
run goes.
"""

from __future__ import annotations

from collections import deque
from typing import Callable, Iterable, Optional

import simpy

from vlatime.timeline.events import ACCELERATOR_STAGES, EventLog


class Lane:
    """A capacity-1 lock on simulated time: FIFO, and free to take when idle.

    `simpy.Resource` would do, but it costs two scheduled events per use even
    when nobody waits; pipelines take the accelerator a few times per cycle, so
    this keeps the common, uncontended case event-free.
    """

    __slots__ = ("env", "busy", "waiters")

    def __init__(self, env: simpy.Environment) -> None:
        self.env = env
        self.busy = False
        self.waiters: deque[simpy.Event] = deque()

    def acquire(self) -> Optional[simpy.Event]:
        """Take the lane now (returns None) or get an event that fires when it is yours."""
        if not self.busy:
            self.busy = True
            return None
        ev = self.env.event()
        self.waiters.append(ev)
        return ev

    def release(self) -> None:
        if self.waiters:
            self.waiters.popleft().succeed()  # ownership passes straight on
        else:
            self.busy = False


class Accelerator:
    """Runs accelerator stages, serialised unless the profile allows overlap."""

    def __init__(self, env: simpy.Environment, log: EventLog, concurrent: bool, detailed: bool = True) -> None:
        self.env = env
        self.log = log
        self.concurrent = concurrent
        self.detailed = detailed
        self._skip = getattr(env, "skip", None)  # the simulator's clock skips what nothing interrupts (exact)
        # Time with at least one stage running, kept as the run goes: the union
        # of millions of spans would cost far more to recover from the log.
        self._active = 0
        self._since = 0.0
        self._busy = 0.0
        if concurrent:
            self._lanes = {s: Lane(env) for s in ACCELERATOR_STAGES}
        else:
            shared = Lane(env)
            self._lanes = {s: shared for s in ACCELERATOR_STAGES}

    def run(
        self,
        stage: int,
        durations: Iterable[float],
        cycle: int,
        obs: int = -1,
        actions: Optional[Iterable[int]] = None,
        on_start: Optional[Callable[[list[float]], None]] = None,
        kind: str = "",
    ):
        """Occupy the accelerator for `durations` back to back (a process step).

        Logs one span per duration (or, when not `detailed`, one span for the
        whole run of pieces: the metrics need only the busy intervals, and a
        10^6-action run then keeps a tenth of the spans). Once the accelerator is acquired the end time
        of every piece is known; `on_start(ends)` receives them before the time
        passes, so streamed actions can be handed over with their ready times
        (a fleet's batching scheduler knows them only an iteration at a time,
        and calls it once per piece). `kind` is the profile stage the pieces
        drew from (`observe`, `expert_step`, ...): one lane needs no name, a
        fleet's scheduler batches a kind with its own (`vlatime.fleet`).
        Returns the list of end times.
        """
        env = self.env
        lane = self._lanes[stage]
        wait = lane.acquire()
        if wait is not None:
            yield wait
        t0 = t = env.now
        ends: list[float] = []
        add = self.log.add
        if self.detailed:
            acts = iter(actions) if actions is not None else None
            for d in durations:
                a = next(acts) if acts is not None else -1
                add(stage, t, t + d, cycle, a, obs)
                t += d
                ends.append(t)
        else:
            for d in durations:
                t += d
                ends.append(t)
            add(stage, t0, t, cycle, -1, obs)
        if on_start is not None:
            on_start(ends)
        if self._active == 0:
            self._since = t0
        self._active += 1
        skip = self._skip
        if t > env.now and (skip is None or not skip(t - env.now)):
            yield env.timeout(t - env.now)
        self._active -= 1
        if self._active == 0:
            self._busy += env.now - self._since
        lane.release()
        return ends

    def busy_ms(self) -> float:
        """Time so far with at least one accelerator stage running."""
        return self._busy + (self.env.now - self._since if self._active else 0.0)
