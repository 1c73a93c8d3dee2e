"""One action on its way to the robot: `vlatime.simulate.robot.Action` (the robot's module imports it from here)."""

from __future__ import annotations

from typing import Optional


class Action:
    """One action on its way to the robot.

    `obs` is the observation it was conditioned on; `ready` the time it
    becomes available to the robot (generation end plus transport);
    `capture` the capture time of that observation (for a blended action, the
    capture times of its sources weighted as the blend); `fresh` the capture
    time of its newest source; `step` the robot timestep it was planned for,
    where a pipeline tracks timesteps; `values` the action vector, where a
    real model produced one (the runtime), else None.
    """

    __slots__ = ("obs", "ready", "capture", "fresh", "step", "cycle", "values")

    def __init__(
        self,
        obs: int,
        ready: float,
        capture: float,
        step: int = -1,
        cycle: int = -1,
        fresh: Optional[float] = None,
        values=None,
    ) -> None:
        self.obs = obs
        self.ready = ready
        self.capture = capture
        self.fresh = capture if fresh is None else fresh
        self.step = step
        self.cycle = obs if cycle < 0 else cycle
        self.values = values
