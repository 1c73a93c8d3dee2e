"""Robots that share a computer's cores: their env.steps slow each other down.

A real fleet's robots each have a computer of their own. A test bench (or the
validation on a small machine) runs several robot processes on a few cores,
and then an env.step that would take e ms alone takes longer while other
robots' steps run beside it. An operating system's scheduler shares a core
among the processes that want it in slices of a few ms, much shorter than a
robot's control period, so the host is modelled as processor sharing: with n
steps running on k cores each advances at min(1, k / n) of its own speed, and
a step of e ms of work ends when its e ms are done.

A core that idled runs the next step slower (the profile's `execute_cold`,
`vlatime.profile.schema.COLD_IDLE_MS`), and on a shared host the idling is
the core's, not the robot's: a robot that halted steps warm on a core its
neighbours kept busy. A step starting while n < k steps run takes the idle
core that was freed last (a scheduler keeps a task near its warm caches), and
it is cold when that core has run no step for `cold_idle_ms` or more (since
the host started, for a core never used); with n >= k steps running, it
shares a busy core and is warm.

`SharedCores.work(ms, cold)` is the hook the robot's control loop spends an action's
execute time through (`vlatime.simulate.robot.Robot.host`); nothing else runs
on the host (the robots' other work, encoding and decoding messages, is the
transport legs' and not shared).
"""

from __future__ import annotations

from typing import Callable, Iterator, Optional

import simpy

from vlatime.profile.schema import COLD_IDLE_MS

#: Work left below this (ms), or this share of the clock's reading, is done: what float
#: rounding leaves of a finished step.
_DONE_MS, _DONE_REL = 1e-9, 1e-12


class SharedCores:
    """`cores` cores shared by processor sharing among the steps running on them."""

    def __init__(self, env: simpy.Environment, cores: int, cold_idle_ms: float = COLD_IDLE_MS) -> None:
        if isinstance(cores, bool) or not isinstance(cores, int) or cores < 1:
            raise ValueError(f"a host has one core or more, got {cores!r}")
        self.env = env
        self.cores = cores
        self._left: dict[simpy.Event, float] = {}  # each running step's work left, ms at full speed
        self._since = env.now
        self._timer = 0  # the generation of the one pending completion timer
        self.cold_idle_ms = cold_idle_ms
        # When the host last went down to j running steps (j < cores): the idle cores, freed last first.
        self._freed = [env.now] * cores
        self.cold_steps = 0
        """Steps that started on a core idle long enough to be cold (and had a cold cost)."""
        self.busy_ms = 0.0
        """Core time the steps used (each step's own ms of work)."""
        self.peak = 0
        """The most steps that ran at once."""

    @property
    def running(self) -> int:
        return len(self._left)

    def rate(self) -> float:
        """How fast each running step advances now, as a share of its own speed."""
        n = len(self._left)
        return min(1.0, self.cores / n) if n else 1.0

    def cold(self) -> bool:
        """Whether a step starting now finds its core cold (see the module docstring)."""
        n = len(self._left)
        return n < self.cores and self.env.now - self._freed[n] >= self.cold_idle_ms

    def work(self, ms: float, cold: Optional[Callable[[], float]] = None) -> Iterator[simpy.Event]:
        """Spend `ms` of work on the host (a SimPy generator: `yield from host.work(ms)`); where
        the step finds its core cold, `cold()` instead (drawn only then), if given."""
        if cold is not None and self.cold():
            ms = cold()
            self.cold_steps += 1
        if ms <= 0:
            return
        self._advance()
        done = self.env.event()
        self._left[done] = float(ms)
        self.busy_ms += ms
        self.peak = max(self.peak, len(self._left))
        self._arm()
        yield done

    def _advance(self) -> None:
        """Take the work done since the last change off every running step."""
        dt = self.env.now - self._since
        if dt > 0 and self._left:
            step = dt * self.rate()
            for ev in self._left:
                self._left[ev] -= step
        self._since = self.env.now

    def _arm(self) -> None:
        """Set a timer for the next step to finish at today's rate (any earlier timer is void)."""
        self._timer += 1
        if not self._left:
            return
        gen, nearest = self._timer, min(self._left.values())
        timer = self.env.timeout(max(nearest, 0.0) / self.rate())
        timer.callbacks.append(lambda _ev: self._fire(gen))

    def _fire(self, gen: int) -> None:
        if gen != self._timer:
            return
        self._advance()
        tol = max(_DONE_MS, abs(self.env.now) * _DONE_REL)
        for ev in [ev for ev, left in self._left.items() if left <= tol]:
            del self._left[ev]
            if len(self._left) < self.cores:
                self._freed[len(self._left)] = self.env.now
            ev.succeed()
        self._arm()
