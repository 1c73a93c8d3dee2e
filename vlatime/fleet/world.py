"""N robots on one clock, their policy servers sharing one accelerator.

Each robot is the single-robot simulator's world (`vlatime.simulate.engine.Engine`:
its own robot, its own policy server, its own stage streams and event log),
running its pipeline's rules unchanged; what the robots share is the clock
and the accelerator (a robot over a network has a link of its own, its
messages drawn from its own streams). Every robot's accelerator is a `Port` onto the fleet's
scheduler, one per accelerator lane (one lane, or one per stage kind for a
profile whose stages may overlap).

A fleet runs until every robot has executed its `actions` actions. A robot
that gets there first keeps running (its `done_at` is `actions`, its
queue endless), so the last robot to finish still shares the server with
all the others, as it would on a real fleet; each robot's metrics are read
over its own first `actions` actions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from vlatime.fleet.costs import BatchCost
from vlatime.fleet.host import SharedCores
from vlatime.fleet.schedulers import Batching, Occupancy, Port
from vlatime.fleet.seeds import robot_seed
from vlatime.fleet.spec import RobotPlan
from vlatime.profile.schema import Profile
from vlatime.simulate.clock import SimClock
from vlatime.simulate.engine import Engine
from vlatime.simulate.network import NetworkRun
from vlatime.simulate.pipelines import PIPELINES
from vlatime.timeline.events import ACCELERATOR_STAGES

#: A robot's queue length in a fleet: never reached; the fleet stops it (see the module docstring).
ENDLESS = 2**62


@dataclass
class Finish:
    """A robot's state the instant its last counted action ended."""

    at_ms: float
    busy_ms: float
    passes: int


class FleetWorld:
    """The robots of `plans` on `profile` (already made deterministic, if the run is) under `batching`;
    robot i crosses `links[i]` to the server (none: the profile's transport alone)."""

    def __init__(
        self,
        plans: Sequence[RobotPlan],
        profile: Profile,
        actions: int,
        seed: int,
        batching: Batching,
        cost: BatchCost,
        detailed: bool = False,
        links: Optional[Sequence[NetworkRun]] = None,
        robot_cores: Optional[int] = None,
    ) -> None:
        self.plans = list(plans)
        self.actions = actions
        self.env = env = SimClock()
        self.host = SharedCores(env, robot_cores) if robot_cores is not None else None
        """The cores every robot's env.steps share (`vlatime.fleet.host`), or None: a computer each."""
        self.occupancy = Occupancy()
        if profile.accelerator_concurrent:
            self.lanes = {s: batching.make(env, cost, self.occupancy) for s in ACCELERATOR_STAGES}
        else:
            one = batching.make(env, cost, self.occupancy)
            self.lanes = {s: one for s in ACCELERATOR_STAGES}
        self.schedulers = list({id(s): s for s in self.lanes.values()}.values())
        self.engines: list[Engine] = []
        self.finish: list[Finish | None] = [None] * len(self.plans)
        for i, plan in enumerate(self.plans):
            link = None if links is None else links[i]
            self.engines.append(self._robot(plan, profile, seed, detailed, link))

    def _robot(
        self, plan: RobotPlan, profile: Profile, seed: int, detailed: bool, link: Optional[NetworkRun]
    ) -> Engine:
        lanes, env = self.lanes, self.env
        eng = Engine(
            profile,
            ENDLESS,
            seed=robot_seed(seed, plan.index),
            transport_ms=plan.params.transport,
            detailed=detailed,
            execution=plan.execution.mode,
            period_ms=plan.execution.period_ms,
            env=env,
            accelerator=lambda e: Port(env, e.log, lanes, detailed),
            network=link,
        )
        eng.robot.done_at = self.actions
        eng.robot.host = self.host
        eng.robot.t0 = plan.offset_ms
        eng.robot.done.callbacks.append(lambda _ev, i=plan.index: self._finished(i))
        pipe = PIPELINES[plan.pipeline](eng, plan.params)
        if plan.offset_ms > 0:
            env.process(self._start_at(plan.offset_ms, pipe, eng))
        else:
            pipe.start()
            env.process(eng.robot.run())
        return eng

    def _start_at(self, at: float, pipe, eng: Engine):
        yield self.env.timeout(at)
        pipe.start()
        self.env.process(eng.robot.run())

    def _finished(self, i: int) -> None:
        eng = self.engines[i]
        port = eng.accelerator
        self.finish[i] = Finish(self.env.now, port.busy_ms(), len(port.waits))

    def run(self) -> None:
        """Run until every robot has executed its actions."""
        dones = [e.robot.done for e in self.engines]
        self.env.run(until=dones[0] if len(dones) == 1 else self.env.all_of(dones))
        self.end_ms = self.env.now
        self.busy_ms = self.occupancy.busy_ms(self.env.now)

    def waits(self, i: int) -> np.ndarray:
        """Robot i's waits for the accelerator (ms), of the passes it asked for before its last counted action."""
        port = self.engines[i].accelerator
        return np.frombuffer(port.waits, dtype=np.float64)[: self.finish[i].passes]
