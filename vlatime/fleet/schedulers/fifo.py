"""`fifo`: today's lane. Passes run one at a time, whole, in the order they asked.

This is the single-robot simulator's `Lane` shared by every robot's server
(and the lane of `vlatime serve`, `vlatime.runtime.server.lane`): a pass
holds the accelerator for all its pieces back to back, nothing batches, and
taking a free lane costs no event. A fleet of one robot under `fifo` is
therefore `vlatime.simulate.simulate`, event for event.
"""

from __future__ import annotations

from vlatime.fleet.schedulers.base import Batch, Port, Scheduler
from vlatime.simulate.accelerator import Lane


class Fifo(Scheduler):
    """First in, first out, one pass at a time (see the module docstring)."""

    name = "fifo"

    def __init__(self, env, cost, occupancy) -> None:
        super().__init__(env, cost, occupancy)
        self.lane = Lane(env)

    def pick(self, now: float) -> Batch | None:  # pragma: no cover - fifo runs no serving process
        return None

    def run(self, port: Port, stage: int, durations, cycle: int, obs=-1, actions=None, on_start=None, kind=""):
        """`Accelerator.run` on the shared lane, counting the wait and the robot's share."""
        env = self.env
        lane = self.lane
        asked = env.now
        wait = lane.acquire()
        if wait is not None:
            yield wait
        t0 = t = env.now
        port.waits.append(t0 - asked)
        ends: list[float] = []
        add = port.log.add
        if port.detailed:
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
        occ = self.occupancy
        occ.enter(t0)
        port.count(t0, t, 1)
        self.iterations += 1
        self.pieces += 1
        skip = getattr(env, "skip", None)
        if t > env.now and (skip is None or not skip(t - env.now)):
            yield env.timeout(t - env.now)
        occ.leave(env.now)
        lane.release()
        return ends
