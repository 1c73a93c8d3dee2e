"""A fleet run's numbers: each robot's, measured as the single-robot simulator measures a run, and the fleet's.

Per robot, over its first `actions` actions and from its own start (its
offset taken off every time):

- everything `vlatime.timeline.metrics` measures (T_action, T_halt, halts,
  staleness, ...), its accelerator utilisation being its *share*: each
  iteration's length divided among the robots in it;
- deadline misses: control ticks at which the robot had no new action to
  command, at its control rate: between two consecutive action starts g
  apart, ceil(g / P) - 1 ticks of period P passed without one;
- queueing delay: for each pass it asked the server for, the time until the
  accelerator started it.

For the fleet: the mean over its robots of each of those, the worst robot's
(`worst.*`, the largest value), the queueing delay over every pass of every
robot, the accelerator's utilisation (time any lane ran / the time until the
last robot finished) and the mean batch (pieces per iteration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from vlatime.fleet.spec import RobotPlan
from vlatime.fleet.world import FleetWorld
from vlatime.timeline.events import EXECUTE
from vlatime.timeline.metrics import Executions, Metrics, measure, stage_spans

#: Per-robot numbers the fleet row averages (and takes the worst of), in its column order.
AVERAGED = (
    "T_action_ms",
    "T_halt_ms",
    "halts_per_100_actions",
    "staleness_ms.mean",
    "staleness_ms.p95",
    "deadline_misses_per_100_actions",
    "accelerator_share",
)
WORST = ("T_action_ms", "T_halt_ms", "staleness_ms.p95", "deadline_misses_per_100_actions", "queue_ms.p95")


def mean_p95(x: np.ndarray) -> dict:
    """Mean and 95th percentile (0 for none)."""
    if x.size == 0:
        return {"mean": 0.0, "p95": 0.0}
    return {"mean": float(x.mean()), "p95": float(np.percentile(x, 95))}


def deadline_misses(starts: np.ndarray, period_ms: float) -> int:
    """Control ticks without a new action (see the module docstring); float noise is no miss."""
    if starts.size < 2:
        return 0
    ticks = np.ceil(np.diff(starts) / period_ms - 1e-9)
    return int(np.maximum(ticks - 1, 0).sum())


@dataclass(frozen=True)
class RobotMetrics:
    """One robot's numbers in a fleet run."""

    plan: RobotPlan
    metrics: Metrics
    deadline_misses: int
    queue_ms: dict
    passes: int

    @property
    def deadline_misses_per_100_actions(self) -> float:
        return 100.0 * self.deadline_misses / self.metrics.actions

    def value(self, name: str) -> float:
        """A number by its column name ('T_halt_ms', 'staleness_ms.p95', 'queue_ms.mean', ...)."""
        return self.row()[name]

    def row(self) -> dict:
        """Its numbers as one flat row."""
        m, p = self.metrics, self.plan
        return {
            "robot": p.index,
            "pipeline": p.pipeline,
            "control_hz": p.control_hz,
            "offset_ms": p.offset_ms,
            "T_action_ms": m.T_action_ms,
            "T_halt_ms": m.T_halt_ms,
            "O_ge_ms": m.O_ge_ms,
            "O_oe_ms": m.O_oe_ms,
            "halts_per_100_actions": m.halts_per_100_actions,
            "staleness_ms.mean": m.staleness_ms["mean"],
            "staleness_ms.p95": m.staleness_ms["p95"],
            "deadline_misses": self.deadline_misses,
            "deadline_misses_per_100_actions": self.deadline_misses_per_100_actions,
            "queue_ms.mean": self.queue_ms["mean"],
            "queue_ms.p95": self.queue_ms["p95"],
            "accelerator_share": m.accelerator_utilisation,
            "actions": m.actions,
            "cycles": m.cycles,
            "startup_ms": m.startup_ms,
            "wall_ms": m.wall_ms,
        }


def robot_metrics(world: FleetWorld, i: int) -> RobotMetrics:
    """Robot i's numbers (see the module docstring)."""
    plan, eng, fin, n = world.plans[i], world.engines[i], world.finish[i], world.actions
    off = plan.offset_ms
    a = eng.log.arrays()
    idx = np.flatnonzero(a["stage"] == EXECUTE)[:n]
    capture = np.frombuffer(eng.robot.capture, dtype=np.float64)[:n] - off
    fresh = capture if not eng.robot.blends else np.frombuffer(eng.robot.fresh, dtype=np.float64)[:n] - off
    ex = Executions(a["start"][idx] - off, a["end"][idx] - off, a["obs"][idx], a["cycle"][idx], capture, fresh)
    spans = {k: (s - off, e - off, c) for k, (s, e, c) in stage_spans(a).items()}
    metrics = measure(ex, spans, fin.busy_ms)
    waits = world.waits(i)
    return RobotMetrics(plan, metrics, deadline_misses(ex.start, plan.period_ms), mean_p95(waits), int(waits.size))


@dataclass
class FleetRun:
    """One fleet simulated once: every robot's numbers and the fleet's."""

    batching: str
    seed: int
    profile: str
    deterministic: bool
    actions: int
    robots: list[RobotMetrics]
    utilisation: float
    wall_ms: float
    iterations: int
    pieces: int
    queue_ms: dict
    closed_form: Optional[object] = None
    """`vlatime.fleet.closed_form.FleetClosedForm`, where it covers the fleet."""
    mix: str = ""
    notes: list = field(default_factory=list)

    @property
    def size(self) -> int:
        return len(self.robots)

    @property
    def batch_mean(self) -> float:
        """Pieces per iteration: 1 under fifo, up to the batch size otherwise."""
        return self.pieces / self.iterations if self.iterations else 0.0

    def row(self) -> dict:
        """The fleet's numbers as one flat row (see the module docstring)."""
        per = [r.row() for r in self.robots]
        out: dict = {"batching": self.batching, "robots": self.size, "seed": self.seed, "mix": self.mix}
        for k in AVERAGED:
            out[k] = float(np.mean([r[k] for r in per]))
        out["queue_ms.mean"] = self.queue_ms["mean"]
        out["queue_ms.p95"] = self.queue_ms["p95"]
        out["accelerator_utilisation"] = self.utilisation
        out["batch_mean"] = self.batch_mean
        for k in WORST:
            out[f"worst.{k}"] = float(max(r[k] for r in per))
        cf = self.closed_form
        out["closed_form.T_action_ms"] = cf.T_action_ms if cf is not None else math.nan
        out["closed_form.T_halt_ms"] = cf.T_halt_ms if cf is not None else math.nan
        return out


def fleet_run(world: FleetWorld, batching: str, seed: int, profile: str, deterministic: bool) -> FleetRun:
    """The numbers of a world that has run."""
    robots = [robot_metrics(world, i) for i in range(len(world.plans))]
    waits = np.concatenate([world.waits(i) for i in range(len(world.plans))])
    end = world.end_ms
    return FleetRun(
        batching=batching,
        seed=seed,
        profile=profile,
        deterministic=deterministic,
        actions=world.actions,
        robots=robots,
        utilisation=world.busy_ms / end if end > 0 else 0.0,
        wall_ms=end,
        iterations=sum(s.iterations for s in world.schedulers),
        pieces=sum(s.pieces for s in world.schedulers),
        queue_ms=mean_p95(waits),
    )
