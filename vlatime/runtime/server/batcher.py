"""The batching lane: pieces of one kind from different connections run as one batched forward.

`vlatime serve --batching static:B:TIMEOUT_MS|continuous[:B]` replaces the
FIFO lane (`vlatime.runtime.server.lane`) with a `BatchLane`, the fleet
simulator's schedulers (`vlatime.fleet.schedulers`) made real. A request's
model work reaches it as passes (`Work`), each of one kind:

- `observe` (the vision share and the prefix pass), or a gated observation's
  `observe_vision`, `predictor` and `observe_rest` (the prefix pass after the gate);
- `expert_step_chunk`, `guided_step`, `expert_step`: a generation, one piece per
  Euler step, RTC guided step or AFM forward.

A pass's `member` holds what its kind's kernel reads and advances; the lane
runs iterations, and an iteration is `kernel(members)`: one piece of every
member at once, one forward over a batch of B (`vlatime.runtime.server.batched_jobs`).
Prefix passes batch with prefix passes, expert steps with expert steps, chunk
steps with chunk steps; kinds never mix. Which passes go together:

- `static`: the passes of one kind wait until B of them are there or the
  oldest has waited TIMEOUT_MS; the batch then runs to its end in lockstep (a
  member with fewer pieces leaves when it is done) and nothing joins it. With
  several kinds due, the one whose oldest pass came first goes first;
- `continuous`: before each iteration, every waiting pass of one kind (up to
  B): the kind whose oldest piece has waited longest (since its pass arrived,
  or since its previous piece ended). A pass with pieces left goes back to
  the front of its kind's queue and joins the next iteration of its kind with
  whatever arrived meanwhile.

Every iteration is one `batch` record in the server log: `lane`, `pass` (the
kind), `size`, `members` (the `[conn, obs]` of each) and its span `t0_ns`,
`t1_ns`. A member's `lane_wait` span runs from its pass's arrival to its
first piece; the kernels log the model spans (`vision`, `observe`,
`predictor`, `generate`) of each member as the FIFO lane's jobs do, each with
the batch's times. Closing the lanes refuses what waits with `LaneClosed`
and stops a batch between two iterations.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from concurrent.futures import Future
from typing import Any, Optional

from vlatime.runtime.server.batching import Batching
from vlatime.runtime.server.lane import LANE_MODES, LANE_STAGES, LaneClosed, Spans

#: The accelerator lane (`LANE_STAGES`) each kind of pass runs on.
KIND_LANE = {
    "observe": "observe",
    "observe_vision": "observe",
    "observe_rest": "observe",
    "predictor": "predictor",
    "expert_step": "generate",
    "expert_step_chunk": "generate",
    "guided_step": "generate",
}


class Work:
    """One pass waiting for, or running on, a batching lane."""

    __slots__ = ("kind", "member", "spans", "done", "arrived", "ready", "started")

    def __init__(self, kind: str, member: Any, spans: Spans) -> None:
        self.kind = kind
        self.member = member
        """Has `kernel(members)`, `finished()` and `result()` (`batched_jobs`)."""
        self.spans = spans
        self.done: Future = Future()
        self.arrived = self.ready = 0
        self.started = False


class BatchLane:
    """A worker thread running passes in batches under a `Batching` policy (see the module docstring)."""

    def __init__(self, name: str, batching: Batching, closing: Optional[threading.Event] = None) -> None:
        if batching.policy not in ("static", "continuous"):
            raise ValueError(f"a batching lane runs static or continuous batching, not {batching.policy!r}")
        self.name, self.batching = name, batching
        self.closing = threading.Event() if closing is None else closing
        self._cond = threading.Condition()
        self._waiting: dict[str, deque[Work]] = {}
        self._queued = 0
        self.iterations = 0
        self.pieces = 0
        self._thread = threading.Thread(target=self._serve, name=f"batch-lane-{name}", daemon=True)
        self._thread.start()

    def submit(self, work: Work) -> Future:
        """Queue `work` behind the waiting passes of its kind; returns its future."""
        with self._cond:
            if self.closing.is_set():
                work.done.set_exception(LaneClosed(f"lane {self.name} is closed: the server is stopping"))
                return work.done
            work.arrived = work.ready = time.monotonic_ns()
            self._waiting.setdefault(work.kind, deque()).append(work)
            self._queued += 1
            self._cond.notify()
        return work.done

    def run(self, work: Work) -> Any:
        """`submit` and wait for the pass's result (an exception in its kernel is raised here)."""
        return self.submit(work).result()

    def queued(self) -> int:
        """Passes waiting (not counting those in the running batch)."""
        return self._queued

    # -- the policies ---------------------------------------------------------------------

    def _take(self, kind: str, n: Optional[int]) -> list[Work]:
        q = self._waiting[kind]
        out = [q.popleft() for _ in range(min(n or len(q), len(q)))]
        self._queued -= len(out)
        return out

    def _pick(self, now: int) -> Optional[tuple[list[Work], bool]]:
        """The members of the next batch and whether it runs to its end, or None to wait."""
        b = self.batching
        best, key = None, 0
        for kind, q in self._waiting.items():
            if not q:
                continue
            if b.policy == "static":
                if len(q) < b.size and q[0].arrived + b.timeout_ms * 1e6 > now:
                    continue
                age = q[0].arrived
            else:
                age = min(w.ready for w in q)
            if best is None or age < key:
                best, key = kind, age
        if best is None:
            return None
        return self._take(best, b.size), b.policy == "static"

    def _due(self) -> Optional[float]:
        """When a static batch falls due though nothing arrives (monotonic ns), or None."""
        if self.batching.policy != "static":
            return None
        times = [q[0].arrived + self.batching.timeout_ms * 1e6 for q in self._waiting.values() if q]
        return min(times) if times else None

    # -- the worker -----------------------------------------------------------------------

    def _serve(self) -> None:
        while True:
            with self._cond:
                picked = None
                while picked is None:
                    if self.closing.is_set():
                        self._refuse_waiting()
                        return
                    now = time.monotonic_ns()
                    picked = self._pick(now) if self._queued else None
                    if picked is None:
                        due = self._due()
                        self._cond.wait(None if due is None else max(0.0, (due - now) / 1e9))
            left = self._iterate(*picked)
            if left:
                with self._cond:
                    self._waiting[left[0].kind].extendleft(reversed(left))
                    self._queued += len(left)

    def _refuse_waiting(self) -> None:
        for q in self._waiting.values():
            while q:
                q.popleft().done.set_exception(LaneClosed(f"lane {self.name} is closed: the server is stopping"))
        self._queued = 0

    def _iterate(self, members: list[Work], through: bool) -> list[Work]:
        """Run iterations of `members` (all of them to their end if `through`, else one);
        returns the members with pieces left."""
        while members:
            if self.closing.is_set():
                for w in members:
                    w.done.set_exception(LaneClosed("the server is stopping"))
                return []
            t0 = time.monotonic_ns()
            for w in members:
                if not w.started:
                    w.started = True
                    w.spans.add("lane_wait", w.arrived, t0)
                    w.done.set_running_or_notify_cancel()
            try:
                members[0].member.kernel([w.member for w in members])
            except BaseException as e:  # the waiting connections re-raise it
                for w in members:
                    w.done.set_exception(e)
                return []
            t1 = time.monotonic_ns()
            self._log(members, t0, t1)
            going = []
            for w in members:
                if w.member.finished():
                    w.done.set_result(w.member.result())
                else:
                    w.ready = t1
                    going.append(w)
            members = going
            if not through:
                return members
        return []

    def _log(self, members: list[Work], t0: int, t1: int) -> None:
        self.iterations += 1
        self.pieces += len(members)
        members[0].spans.log.write(
            {
                "kind": "batch",
                "lane": self.name,
                "pass": members[0].kind,
                "size": len(members),
                "members": [[w.spans.conn, w.spans.obs] for w in members],
                "t0_ns": t0,
                "t1_ns": t1,
            }
        )

    def close(self, timeout: float = 5.0) -> None:
        """Refuse the waiting passes, stop a running batch at its next iteration, stop the thread."""
        with self._cond:
            self.closing.set()
            self._cond.notify_all()
        self._thread.join(timeout)


class BatchLanes:
    """The batching lane of each accelerator stage kind: one shared lane, or one per kind (`Lanes`' modes)."""

    def __init__(self, batching: Batching, mode: str = "shared") -> None:
        if mode not in LANE_MODES:
            raise ValueError(f"lane mode {mode!r} is not one of {LANE_MODES}")
        self.mode, self.batching = mode, batching
        self.closing = threading.Event()
        if mode == "shared":
            one = BatchLane("shared", batching, self.closing)
            self._lanes = {k: one for k in LANE_STAGES}
        else:
            self._lanes = {k: BatchLane(k, batching, self.closing) for k in LANE_STAGES}

    def __getitem__(self, stage: str) -> BatchLane:
        return self._lanes[stage]

    def of(self, kind: str) -> BatchLane:
        """The lane passes of `kind` run on."""
        return self._lanes[KIND_LANE[kind]]

    def close(self, timeout: float = 5.0) -> None:
        self.closing.set()
        end = time.monotonic() + timeout
        for lane in {id(x): x for x in self._lanes.values()}.values():
            lane.close(max(0.0, end - time.monotonic()))
