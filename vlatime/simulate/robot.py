"""The robot: it executes actions from its queue, one at a time, in order.

How long an action lasts, and when the next may start, is the execution mode:

- `measured`: each action lasts the profile's `execute` time (a simulator
  step, as the LIBERO clients time it) and the next starts as soon as it is
  there: back to back, no pacing;
- `period`: a real robot on a fixed control rate. Actions start on the
  absolute grid t0 + k P (t0 = 0) and last one period P; an action that is
  not there at a tick waits for the next one;
- `paced`: openpi-client's `Runtime`, lerobot's control loops. A step waits
  for its action (w), executes it (e) and sleeps out the rest of the period,
  so it lasts max(P, w + e); the next step starts when it ends, and an
  overrun is never repaid. The action is commanded from its start until the
  next step begins.

A pipeline fills the queue (`push`, `extend`, `replace`, `keep`) and reacts through
hooks: `on_start(action, i)` when action i starts, `on_finish(action, i)` when
its span ends, and `after_step(action, i)`, which may return a generator of
blocking work the control loop does right after executing the action (e.g.
lerobot's observation send). With `tick` set, the loop never waits for an
action: an empty queue costs a tick, during which `on_idle()` may do blocking
work too (lerobot's client keeps ticking and observing).
"""

from __future__ import annotations

from array import array
from collections import deque
from typing import Callable, Iterable, Iterator, Optional

import simpy

from vlatime.errors import VlatimeError
from vlatime.profile.schema import COLD_IDLE_MS
from vlatime.simulate.action import Action
from vlatime.timeline.events import EXECUTE

EXECUTION_MODES = ("measured", "period", "paced")

#: A ticking robot that idles this many ticks in a row is stuck, not waiting.
IDLE_TICKS_LIMIT = 100_000

Work = Optional[Iterator]
"""Blocking work in the control loop: a generator to run, or None."""


class Robot:
    """Executes actions from its queue in the chosen execution mode (see the module docstring)."""

    def __init__(
        self,
        env: simpy.Environment,
        log,
        execute: Optional[Callable[[Action], float]],
        n_actions: int,
        mode: str = "measured",
        period_ms: Optional[float] = None,
        draw: Optional[Callable[[], float]] = None,
    ) -> None:
        self.env = env
        self.log = log
        self.execute = execute
        """Carries out one action and returns how long it took (ms): drawn from the
        profile in simulation, the real env.step in the runtime."""
        self.draw = draw
        """The execute time where it does not depend on the action (a profile's
        draw): the simulator passes it instead of `execute`, which saves a call
        per action on the hot path."""
        if execute is None:
            self.execute = lambda action: draw()
        self.n_actions = n_actions
        self.done_at = n_actions
        """`done` fires when this many actions have finished: a fleet's robots run
        on past it, so the last robot to get there still shares the server with them all."""
        self.mode = mode
        self.period_ms = period_ms
        self.t0 = 0.0
        """When the robot's clock starts: the origin of its control grid (a fleet staggers its robots)."""
        self.queue: deque[Action] = deque()
        self.executed = 0
        self.on_start: Optional[Callable[[Action, int], None]] = None
        self.on_finish: Optional[Callable[[Action, int], None]] = None
        self.after_step: Optional[Callable[[Action, int], Work]] = None
        self.on_idle: Optional[Callable[[], Work]] = None
        self.tick: Optional[float] = None
        self.host = None
        """Where the robot's execute time is spent when it shares cores with other robots
        (`vlatime.fleet.host.SharedCores`: `yield from host.work(ms, cold)`); None: its own computer."""
        self.cold_draw: Optional[Callable[[], float]] = None
        """The execute time of a cold step (the profile's `execute_cold`), one that starts
        `cold_idle_ms` or more after the robot's previous step ended (the robot's clock start
        for the first; with a `host`, the host judges by its cores); None: every step is `execute`'s."""
        self.cold_idle_ms = COLD_IDLE_MS
        self.settle = False
        """Let what this instant woke (a request a hook just started) run before the
        action's execution: a real env.step blocks the loop, so the runtime needs it,
        and so does a simulated robot whose requests cost it time (`hold`)."""
        self._free_at, self._owed = 0.0, 0.0  # `hold`: the thread's sends, done at / owed after a step
        self._watch: dict[int, simpy.Event] = {}
        self._calls: dict[int, Callable[[], None]] = {}
        self.capture = array("d")
        self.blends = False
        """Set by a pipeline whose actions blend several observations: only then
        does an action's newest source differ from its capture, and only then is
        it recorded apart (see `fresh`)."""
        self._fresh = array("d")
        self._started = 0
        self._idle = 0  # ticks in a row without an action
        self.done = env.event()
        self._wake: Optional[simpy.Event] = None
        self._stepping: Optional[bool] = None  # an action's execution under way (`_run_general` keeps it)
        self._stepped: Optional[simpy.Event] = None

    # -- what pipelines read and call ---------------------------------------------------

    @property
    def fresh(self) -> array:
        """Each executed action's newest source capture time: `capture` itself
        unless the pipeline `blends`."""
        return self._fresh if self.blends else self.capture

    @property
    def started(self) -> int:
        """Actions that have started executing (the one in progress included)."""
        return self._started

    def received(self) -> int:
        """Queued actions that have arrived (ready now), i.e. what a client holds.

        An action due at this very instant has arrived: float rounding of its
        ready time is no delay (the tolerance the metrics use for halts)."""
        now = self.env.now
        due = now + 1e-9 * max(1.0, now)
        n = 0
        for a in self.queue:
            if a.ready > due:
                break
            n += 1
        return n

    def when_finished(self, index: int) -> simpy.Event:
        """An event that fires when action `index` (global) finishes; already
        triggered if it has."""
        ev = self.env.event()
        if index < self.executed:
            ev.succeed()
        else:
            self._watch[index] = ev
        return ev

    def call_at_finish(self, index: int, fn: Callable[[], None]) -> None:
        """Call `fn()` the instant action `index` finishes, before the robot takes
        its next action (at once if it has finished): for a client that looks
        at its queue then, as StreamingVLA's does at the top of its loop."""
        if index < self.executed:
            fn()
        else:
            self._calls[index] = fn

    def when_stepped(self) -> Optional[simpy.Event]:
        """None unless an action is being executed; else an event that fires as its execution
        ends, before the control loop's work after it (`after_step`). The live client's one
        thread runs an env.step to its end before it takes a frame that came meanwhile."""
        if self._stepping is None:  # the hookless measured loop keeps no flag: a span is its execution
            return self.when_finished(self.executed) if self._started > self.executed else None
        if not self._stepping:
            return None
        if self._stepped is None:
            self._stepped = self.env.event()
        return self._stepped

    def push(self, action: Action) -> None:
        self.queue.append(action)
        self._notify()

    def extend(self, actions: Iterable[Action]) -> None:
        self.queue.extend(actions)
        self._notify()

    def replace(self, actions: Iterable[Action]) -> None:
        """Drop every queued (not yet started) action and queue these instead."""
        self.queue.clear()
        self.queue.extend(actions)
        self._notify()

    def keep(self, n: int) -> None:
        """Drop every queued action past the first `n`: the plan is cut short
        (RTC keeps only the frozen actions a boundary's inference will not replace)."""
        q = self.queue
        while len(q) > n:
            q.pop()

    def hold(self, ms: float) -> None:
        """The control thread spends `ms` on other work than stepping (a request's capture
        and send: the profile's `send`). Asked during a step, it is spent once the step
        ends (a real env.step blocks the thread); else from now. The next step waits for it."""
        if self._stepping:
            self._owed += ms
        else:
            self._free_at = max(self._free_at, self.env.now) + ms

    # -- the control loop ---------------------------------------------------------------

    def _notify(self) -> None:
        w = self._wake
        if w is not None and not w.triggered:
            self._wake = None
            w.succeed()

    def _start_time(self, ready: float) -> float:
        start = max(self.env.now, ready)
        if self.mode == "period":
            P, t0 = self.period_ms, self.t0
            k = -(-(start - t0) // P)  # the first tick at or after `start`
            start = t0 + k * P
        return start

    def _count_idle_tick(self) -> None:
        self._idle += 1
        if self._idle > IDLE_TICKS_LIMIT:
            raise VlatimeError(
                f"no action for {IDLE_TICKS_LIMIT:,} ticks in a row after {self.executed} actions: "
                "the pipeline's rules never give the robot another one"
            )

    def _finish(self, a: Action, i: int, start: float, end: float) -> None:
        log = self.log
        log.add(EXECUTE, start, end, a.cycle, i, a.obs)
        self.executed = i + 1
        if self._watch:
            ev = self._watch.pop(i, None)
            if ev is not None:
                ev.succeed()
        if self._calls:
            fn = self._calls.pop(i, None)
            if fn is not None:
                fn()
        if self.on_finish is not None:
            self.on_finish(a, i)
        if i + 1 == self.done_at:
            self.done.succeed()  # the run ends with its last action, not with work after it

    def run(self) -> Iterator:
        """The control loop (a SimPy process generator): executes `n_actions`
        actions. Which loop runs is chosen here, from the hooks set by then."""
        if (
            self.mode == "measured"
            and self.tick is None
            and not self.settle
            and self.after_step is None
            and self.host is None
            and self.cold_draw is None
        ):
            return self._run_measured()
        return self._run_general()

    def _run_measured(self):
        """`_run_general` for the common case, `measured` with nothing blocking:
        the same steps in the same order, inlined, as one simulated action is
        the hot path of every run."""
        env, q = self.env, self.queue
        timeout = env.timeout
        capture = self.capture.append
        fresh = self._fresh.append if self.blends else None
        log = self.log
        l_stage, l_start, l_end = log.stage.append, log.start.append, log.end.append
        l_cycle, l_action, l_obs = log.cycle.append, log.action.append, log.obs.append
        execute, draw = self.execute, self.draw
        watch, calls = self._watch, self._calls
        # The simulator's clock may skip a wait that nothing can interrupt (exact: see SimClock).
        skip = getattr(env, "skip", None)
        n, done_at = self.n_actions, self.done_at
        i = 0
        while i < n:
            while not q:
                self._wake = env.event()
                yield self._wake
            a = q.popleft()
            now = env.now
            start = a.ready
            if start > now:
                if skip is None or not skip(start - now):
                    yield timeout(start - now)
            else:
                start = now
            self._started = i + 1
            if self.on_start is not None:
                self.on_start(a, i)
            capture(a.capture)
            if fresh is not None:
                fresh(a.fresh)
            d = draw() if draw is not None else execute(a)
            if skip is None or not skip(d):
                yield timeout(d)
            l_stage(EXECUTE)
            l_start(start)
            l_end(env.now)
            l_cycle(a.cycle)
            l_action(i)
            l_obs(a.obs)
            self.executed = i + 1
            if watch:
                ev = watch.pop(i, None)
                if ev is not None:
                    ev.succeed()
            if calls:
                fn = calls.pop(i, None)
                if fn is not None:
                    fn()
            if self.on_finish is not None:
                self.on_finish(a, i)
            i += 1
            if i == done_at:
                self.done.succeed()

    def _send_owed(self) -> None:
        """A step ended: what the thread was asked to send during it, it sends now."""
        if self._owed:
            self._free_at, self._owed = max(self._free_at, self.env.now) + self._owed, 0.0

    def _run_general(self):
        env, q = self.env, self.queue
        timeout = env.timeout
        capture = self.capture.append
        fresh = self._fresh.append if self.blends else None
        mode, P = self.mode, self.period_ms
        skip = getattr(env, "skip", None)
        tick = self.tick
        step_start = idle_from = self.t0
        cold = self.cold_draw if mode != "period" else None
        self._stepping = False
        i = 0
        while i < self.n_actions:
            if q and (tick is None or q[0].ready <= env.now):
                self._idle = 0
            elif tick is None:
                while not q:
                    self._wake = env.event()
                    yield self._wake
            else:
                # No action this tick: it costs the tick, and on_idle may do blocking work.
                tick_start = env.now
                self._count_idle_tick()
                if self.on_idle is not None:
                    work = self.on_idle()
                    if work is not None:
                        yield from work
                rest = tick_start + tick - env.now
                if rest > 0 and (skip is None or not skip(rest)):
                    yield timeout(rest)
                step_start = env.now
                continue
            a = q.popleft()
            start = self._start_time(a.ready)
            if start > env.now and (skip is None or not skip(start - env.now)):
                yield timeout(start - env.now)
            self._started = i + 1
            if self.on_start is not None:
                self.on_start(a, i)
            capture(a.capture)
            if fresh is not None:
                fresh(a.fresh)
            if self.settle:
                yield timeout(0)
            if self._free_at > env.now:
                yield timeout(self._free_at - env.now)  # the requests it just sent
            idle_from = max(idle_from, self._free_at)  # sending is no idle time
            self._stepping = True
            e = self.execute(a)
            if mode == "period":
                e = P
            if self.host is not None and mode != "period":
                yield from self.host.work(e, cold)  # a step shares the robots' cores: it may take longer than e
            else:
                if cold is not None and env.now - idle_from >= self.cold_idle_ms:
                    e = cold()
                if skip is None or not skip(e):
                    yield timeout(e)
            idle_from, self._stepping = env.now, False
            self._send_owed()
            if self._stepped is not None:
                self._stepped, stepped = None, self._stepped
                stepped.succeed()
            if mode == "measured":
                # Finished when executed: blocking work after it is robot idle time.
                self._finish(a, i, start, env.now)
            if self.after_step is not None:
                work = self.after_step(a, i)
                if work is not None:
                    yield from work
            if mode != "measured":
                # Commanded until the step ends: at least one period after it began.
                end = max((step_start if mode == "paced" else start) + P, env.now)
                if end > env.now and (skip is None or not skip(end - env.now)):
                    yield timeout(end - env.now)
                self._finish(a, i, start, end)
            step_start = env.now
            i += 1
