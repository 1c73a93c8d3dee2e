"""The hook a batching policy implements: which waiting passes run on the shared accelerator next, and together.

A robot's policy server (`vlatime.simulate.server.SimServer`, unchanged)
asks its accelerator to run a *pass*: the pieces of one stage kind
(`observe`, `expert_step`, `expert_step_chunk`, ...), each piece the latency
its stage drew for that robot alone (`Accelerator.run`'s arguments). In a
fleet each robot's accelerator is a `Port` onto the fleet's `Scheduler` (one
per accelerator lane), which decides when each pass runs and with whom.

The shape is SimPy's `resources/base.py`: the base class keeps the queues and
the machinery (the serving process, the clock, the accounting); a policy
fills in only what is its own:

- `pick(now)`: the `Batch` to run now (one kind, its members, how many
  iterations), or None to leave the accelerator idle;
- `due(now)`: when a waiting batch falls due though nothing arrives (a
  batching timeout), or None;
- `resume(batch, left)`: what becomes of the members that still have pieces
  when the batch gives the accelerator back (continuous batching queues them
  again).

A batch runs as iterations. Each runs one piece of every member that still
has one and lasts what one pass over a batch of that size costs (a draw from
`BatchCost`); a lone piece lasts its own draw, so a batch of one is the
single-robot simulator's pass. Every member's piece ends with the iteration,
and a streaming server is told each end as the iteration starts (`on_start`),
so a robot gets its actions iteration by iteration. Ties are broken by
arrival order: simultaneous events run in the order SimPy schedules them, so
a run is the same every time.

`fifo` needs none of the machinery: it overrides `run` with the lane of the
single-robot simulator (`vlatime.simulate.accelerator.Lane`), which costs no
event when nobody waits.
"""

from __future__ import annotations

from array import array
from collections import deque
from dataclasses import dataclass
from typing import Callable, ClassVar, Iterable, Optional

import simpy

from vlatime.timeline.events import STAGE_NAMES, EventLog


class Occupancy:
    """Time with at least one lane of the accelerator busy, kept as the run goes
    (the arithmetic of `Accelerator.busy_ms`, so one robot alone reads the same)."""

    __slots__ = ("active", "since", "busy")

    def __init__(self) -> None:
        self.active = 0
        self.since = 0.0
        self.busy = 0.0

    def enter(self, t0: float) -> None:
        if self.active == 0:
            self.since = t0
        self.active += 1

    def leave(self, now: float) -> None:
        self.active -= 1
        if self.active == 0:
            self.busy += now - self.since

    def busy_ms(self, now: float) -> float:
        return self.busy + (now - self.since if self.active else 0.0)


class Port:
    """One robot's accelerator in a fleet: its server calls `run` as it would
    `Accelerator.run`, and the pass goes to the scheduler of its stage's lane.

    It keeps what the fleet's metrics read about this robot: each pass's wait
    for the accelerator (`waits`, ms from asking to its first piece starting)
    and its share of the accelerator's time (`share`: each iteration's length
    divided among its members).
    """

    __slots__ = ("env", "log", "lanes", "detailed", "waits", "share", "_until", "_b")

    def __init__(self, env: simpy.Environment, log: EventLog, lanes: dict, detailed: bool) -> None:
        self.env = env
        self.log = log
        self.lanes = lanes
        self.detailed = detailed
        self.waits = array("d")
        self.share = 0.0
        self._until = 0.0  # the end of the iteration it is in, and that iteration's size
        self._b = 1

    def run(self, stage, durations, cycle, obs=-1, actions=None, on_start=None, kind=""):
        return self.lanes[stage].run(self, stage, durations, cycle, obs, actions, on_start, kind or STAGE_NAMES[stage])

    def count(self, now: float, end: float, b: int) -> None:  # (`Pass.begin` inlines it)
        """A piece of this robot's runs from `now` to `end` in a batch of `b`."""
        self.share += (end - now) / b
        self._until, self._b = end, b

    def busy_ms(self) -> float:
        """Its share of the accelerator so far (an iteration under way counts up to now)."""
        ahead = self._until - self.env.now
        return self.share - (ahead / self._b if ahead > 0 else 0.0)


class Pass:
    """One `Accelerator.run` call of one robot, waiting or under way."""

    __slots__ = ("port", "stage", "kind", "pieces", "next", "cycle", "obs", "actions", "on_start")
    __slots__ += ("arrived", "ready", "done", "ends", "span")

    def __init__(self, port: Port, stage: int, kind: str, pieces: list, cycle: int, obs: int, actions, on_start, now):
        self.port = port
        self.stage = stage
        self.kind = kind
        self.pieces = pieces
        self.next = 0  # the piece to run next
        self.cycle = cycle
        self.obs = obs
        self.actions = None if actions is None else list(actions)
        self.on_start: Optional[Callable[[list[float]], None]] = on_start
        self.arrived = now
        self.ready = now  # when its next piece could have run: arrival, then each iteration's end
        self.done: Optional[simpy.Event] = None
        self.ends: list[float] = []
        self.span = -1  # its last span in the log, extended while its pieces run back to back

    def begin(self, now: float, end: float, b: int) -> bool:
        """Its next piece runs from `now` to `end` in a batch of `b`: count, log, hand
        over, and move on to the piece after. Returns whether that was its last."""
        port = self.port
        i = self.next
        if i == 0:
            port.waits.append(now - self.arrived)
        port.share += (end - now) / b
        port._until, port._b = end, b
        log = port.log
        if port.detailed:
            log.add(self.stage, now, end, self.cycle, self.actions[i] if self.actions is not None else -1, self.obs)
        elif self.span >= 0 and log.end[self.span] == now:
            log.end[self.span] = end  # one span per run of pieces, as `Accelerator` logs without detail
        else:
            log.add(self.stage, now, end, self.cycle, -1, self.obs)
            self.span = len(log.end) - 1
        if self.on_start is not None:
            self.on_start([end])
        self.next = i + 1
        self.ends.append(end)
        return i + 1 == len(self.pieces)


@dataclass
class Batch:
    """What a policy picks: `members` (passes of one `kind`) run together for
    `iterations` iterations (None: until every member has run all its pieces)."""

    kind: str
    members: list
    iterations: Optional[int] = None


class Scheduler:
    """The shared accelerator's lane under a batching policy (see the module docstring)."""

    name: ClassVar[str] = ""

    def __init__(self, env: simpy.Environment, cost, occupancy: Occupancy) -> None:
        self.env = env
        self.cost = cost
        """`BatchCost`: `draw(kind, b)` is the length of an iteration of b >= 2 pieces."""
        self.occupancy = occupancy
        self.waiting: dict[str, deque[Pass]] = {}
        self.queued = 0
        self.iterations = 0
        """Iterations run (a fifo pass counts as one)."""
        self.pieces = 0
        """Pieces run over those iterations: pieces / iterations is the mean batch."""
        self._wake: Optional[simpy.Event] = None
        self._serving = False

    # -- what a policy implements -------------------------------------------------------

    def pick(self, now: float) -> Optional[Batch]:
        """The batch to run now (its members taken from the queues with `take`), or None."""
        raise NotImplementedError

    def due(self, now: float) -> Optional[float]:
        """When a waiting batch falls due if nothing else happens; None: only an arrival changes anything."""
        return None

    def resume(self, batch: Batch, left: list) -> None:
        """The members of `batch` that still have pieces, when it gives the accelerator back."""

    # -- what a policy may use ----------------------------------------------------------

    def take(self, kind: str, n: int) -> list:
        """The first `n` waiting passes of `kind` (fewer if fewer wait), out of the queue."""
        q = self.waiting[kind]
        out = [q.popleft() for _ in range(min(n, len(q)))]
        self.queued -= len(out)
        return out

    def put_back(self, kind: str, passes: Iterable[Pass]) -> None:
        """Passes at the front of their kind's queue, in their order."""
        q = self.waiting[kind]
        passes = list(passes)
        q.extendleft(reversed(passes))
        self.queued += len(passes)

    # -- the machinery ------------------------------------------------------------------

    def run(self, port: Port, stage: int, durations, cycle: int, obs=-1, actions=None, on_start=None, kind=""):
        """One pass as a process step (what `Port.run` gives the server): returns its pieces' end times."""
        env = self.env
        p = Pass(port, stage, kind, list(durations), cycle, obs, actions, on_start, env.now)
        if not p.pieces:
            return p.ends
        p.done = env.event()
        q = self.waiting.get(kind)
        if q is None:
            q = self.waiting[kind] = deque()
        q.append(p)
        self.queued += 1
        if not self._serving:
            self._serving = True
            env.process(self._serve())
        self._poke()
        yield p.done
        return p.ends

    def _poke(self, _event=None) -> None:
        w = self._wake
        if w is not None and not w.triggered:
            self._wake = None
            w.succeed()

    def _serve(self):
        env = self.env
        while True:
            batch = self.pick(env.now) if self.queued else None
            if batch is None:
                self._wake = wake = env.event()
                when = self.due(env.now) if self.queued else None
                if when is not None:
                    env.timeout(max(0.0, when - env.now)).callbacks.append(self._poke)
                yield wake
                continue
            left = yield from self._iterate(batch)
            if left:
                self.resume(batch, left)

    def _length(self, members: list) -> float:
        """The next iteration's length: a lone piece's own draw, else the batch's."""
        b = len(members)
        head = members[0]
        self.iterations += 1
        self.pieces += b
        return head.pieces[head.next] if b == 1 else self.cost.draw(head.kind, b)

    def _iterate(self, batch: Batch):
        """Run `batch`; returns its members with pieces left (see `Batch`)."""
        if batch.iterations is None and all(p.on_start is None for p in batch.members):
            return (yield from self._run_through(batch.members))
        env, occ = self.env, self.occupancy
        skip = getattr(env, "skip", None)
        members, left = batch.members, batch.iterations
        while members and left != 0:
            now = env.now
            end = now + self._length(members)
            b = len(members)
            last = [p.begin(now, end, b) for p in members]
            occ.enter(now)
            if end > now and (skip is None or not skip(end - now)):
                yield env.timeout(end - now)
            occ.leave(env.now)
            going = []
            for p, finished in zip(members, last):
                if finished:
                    p.done.succeed(p.ends)
                else:
                    p.ready = env.now
                    going.append(p)
            members = going
            if left is not None:
                left -= 1
            # With nothing else waiting, the next decision would take these again: take them.
            if left == 0 and members and not self.queued:
                left = 1
        return members

    def _run_through(self, members: list):
        """A batch that runs to its end and hands nothing over on the way: its
        iterations are laid out at once, and time passes only to each member's end
        (the same times and draws as iteration by iteration, fewer events)."""
        env, occ = self.env, self.occupancy
        skip = getattr(env, "skip", None)
        t = env.now
        occ.enter(t)
        finishing: list[tuple[float, list]] = []
        while members:
            end = t + self._length(members)
            b = len(members)
            done = [p for p in members if p.begin(t, end, b)]
            if done:
                finishing.append((end, done))
                members = [p for p in members if p.next < len(p.pieces)]
            t = end
        for end, done in finishing:
            if end > env.now and (skip is None or not skip(end - env.now)):
                yield env.timeout(end - env.now)
            for p in done:
                p.done.succeed(p.ends)
        occ.leave(env.now)
        return []
