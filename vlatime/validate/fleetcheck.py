"""A real fleet's runs beside their replays and the fleet simulator's prediction, per robot and for the fleet.

- **measured**: each robot's run (its client's log, the server's spans for
  its requests), measured by `metrics.compute` from its own start;
- **replay**: that robot's run replayed by the single-robot simulator, fed
  its own stage durations in order (`convert.replay_profile`): what the robot
  measured already holds what the other robots cost it (a batched pass's
  span, the queue for the server), so the replay checks the pipeline's rules
  on a robot of a fleet as a single-robot validation does;
- **predicted**: robot i of the fleet simulator (`vlatime.fleet`), N robots
  started when the real ones started, under the same batching, over the same
  link, on the prediction profile, over several seeds: what a team would have
  been told before buying anything;
- **at robot speed**: the same prediction with the robots' own stage
  (`ROBOT_STAGES`: env.step, the control loop around it) scaled to the mean
  the robots measured. Robots that share a core (two cores: all of them on
  one) run their env.steps slower than the profile's robot alone, which a real
  fleet's robots do not: this column takes that out and leaves the server's
  side (its batches, its queue, its speed) to the model. A message's leg is
  not retimed: measured in a fleet it holds the robot's wait for the others'
  work on the server (its log has its own spans only), which the simulator
  queues by itself.

The fleet's row is the mean over its robots of each (a prediction's seeds
averaged robot by robot first). `batches` are the server's own numbers:
per kind of pass, how many iterations ran and how many members each held
(the server log's `batch` records, `vlatime.runtime.server.batcher`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Optional, Sequence

import numpy as np

from vlatime.profile.batch import curve
from vlatime.profile.schema import Profile
from vlatime.runtime import logs
from vlatime.runtime.convert import LiveRun, replay_profile, to_run
from vlatime.simulate.run import simulate
from vlatime.timeline.metrics import Metrics
from vlatime.validate.fidelity import ROWS, TARGETS, at_run_speed, error, stage_drift

#: The stage that runs on a robot's own cores alone (see the module docstring).
ROBOT_STAGES = ("execute",)
#: The rows a fleet's table shows, of `fidelity.ROWS`.
FLEET_ROWS = ("T_action_ms", "T_halt_ms", "halts_per_100_actions", "staleness_p95_ms", "accelerator_utilisation")
_READ = dict(ROWS)


@dataclass
class RobotCheck:
    """One robot of a real fleet: its run, its replay and its prediction."""

    robot: int
    log: str
    start_ms: float
    measured: Metrics
    replay: Metrics
    predicted: list[Metrics]
    drift: dict[str, float] = field(default_factory=dict)
    at_robot_speed: list[Metrics] = field(default_factory=list)
    faults: list[str] = field(default_factory=list)


@dataclass
class FleetCheck:
    """One real fleet (a pipeline, a batching policy, N robots, a link) and its checks."""

    label: str
    pipeline: str
    batching: str
    network: Optional[str]
    checks: list[RobotCheck]
    batches: dict = field(default_factory=dict)
    load_before: float = 0.0
    load_after: float = 0.0
    predicted_from: str = ""
    server_log: str = ""
    window_ns: tuple[int, int] = (0, 0)
    """The fleet's runs, from the first robot's start to the last one's end (monotonic ns)."""

    @property
    def robots(self) -> int:
        return len(self.checks)

    def rows(self) -> list[dict]:
        """Per robot, then the fleet (`robot` None): each metric of `FLEET_ROWS` measured,
        replayed and predicted (mean, min, max over seeds), with the errors."""
        out = [dict(robot=c.robot, **_row(name, c)) for c in self.checks for name in FLEET_ROWS]
        for name in FLEET_ROWS:
            read = _READ[name]
            m = float(np.mean([read(c.measured) for c in self.checks]))
            r = float(np.mean([read(c.replay) for c in self.checks]))
            per_seed = np.mean([[read(p) for p in c.predicted] for c in self.checks], axis=0)
            row = _values(name, m, r, per_seed)
            if all(c.at_robot_speed for c in self.checks):
                _at_robot_speed(row, [read(p) for c in self.checks for p in c.at_robot_speed], m)
            out.append(dict(robot=None, **row))
        return out

    def meets(self, column: str) -> dict[str, bool]:
        """Whether the fleet's T_action and T_halt are within the issue's targets for `column`."""
        by = {r["metric"]: r for r in self.rows() if r["robot"] is None}
        return {k: abs(by[k][f"{column}_error"]) <= tol for k, tol in TARGETS[column].items()}


def _values(name: str, m: float, r: float, ps: np.ndarray) -> dict:
    return {
        "metric": name,
        "measured": m,
        "replay": r,
        "replay_error": error(r, m),
        "predicted": float(ps.mean()),
        "predicted_min": float(ps.min()),
        "predicted_max": float(ps.max()),
        "predicted_error": error(float(ps.mean()), m),
    }


def _row(name: str, c: RobotCheck) -> dict:
    read = _READ[name]
    row = _values(name, read(c.measured), read(c.replay), np.array([read(p) for p in c.predicted]))
    if c.at_robot_speed:
        _at_robot_speed(row, [read(p) for p in c.at_robot_speed], read(c.measured))
    return row


def _at_robot_speed(row: dict, values: list[float], measured: float) -> None:
    """Add the mean of `values` (the retimed prediction's) and its error against `measured` to `row`."""
    rt = float(np.mean(values))
    row.update(at_robot_speed=rt, at_robot_speed_error=error(rt, measured))


def served_curves(predict_from: Profile, base: Profile) -> Profile:
    """`predict_from` (a served profile) with `base`'s batch curves (the in-process profile's),
    each scaled by how much slower its stage ran through the server: the served stage's mean
    over the curve's batch-1 point. A stage the serving stack did not measure keeps its curve."""
    st, out = predict_from.stages, {}
    for stage in base.stages.batch:
        points = curve(base.stages, stage)
        served = getattr(st, stage, None)
        one = points.get(1)
        ratio = served.mean() / one.mean() if served is not None and one is not None and one.mean() > 0 else 1.0
        out[stage] = {b: d.scaled(ratio) for b, d in base.stages.batch[stage].items()}
    return predict_from.model_copy(update={"stages": st.model_copy(update={"batch": out})})


def predict(
    pipeline: str,
    params: dict,
    profile: Profile,
    batching: str,
    starts_ms: Sequence[float],
    actions: int,
    execute: str,
    network,
    seeds: int,
    robot_cores: Optional[int] = None,
):
    """The fleet simulator's runs (one per seed) of `len(starts_ms)` robots of `pipeline`, robot i
    starting at `starts_ms[i]`, under `batching`, over the link `network` (or none), the robots'
    env.steps on `robot_cores` shared cores (None: a computer each)."""
    from vlatime.fleet.run import plan_fleet, simulate_fleet
    from vlatime.fleet.schedulers import parse_batching
    from vlatime.fleet.spec import Group

    hz = 1000.0 / profile.control_period_ms if profile.control_period_ms else 20.0
    plans = plan_fleet([Group(pipeline)], len(starts_ms), profile, hz, execute, 0.0, params)
    plans = [replace(p, offset_ms=float(s)) for p, s in zip(plans, starts_ms)]
    policy = parse_batching(batching)
    return [
        simulate_fleet(plans, profile, policy, actions, seed=s, network=network, robot_cores=robot_cores)
        for s in range(seeds)
    ]


def starts(runs: Sequence[LiveRun]) -> list[float]:
    """Each robot's start (its first observation) after the first robot's, in ms."""
    t0 = [int(r.start.get("t0_ns", 0)) for r in runs]
    return [(t - min(t0)) / 1e6 for t in t0]


def check_fleet(
    label: str,
    pipeline: str,
    params: dict,
    batching: str,
    network,
    run_logs: Sequence,
    profile: Profile,
    execute: str,
    seeds: int,
    robot_cores: Optional[int] = None,
) -> FleetCheck:
    """The checks of one finished fleet whose robots' logs are `run_logs`, predicted from `profile`
    with the robots' env.steps on `robot_cores` shared cores (None: a computer each)."""
    from vlatime.validate.run import with_saliency

    runs = [to_run(logs.read(p)) for p in run_logs]
    at = starts(runs)
    n = min(r.actions for r in runs)
    predicted = predict(pipeline, params, profile, batching, at, n, execute, network, seeds, robot_cores)
    drifts = [stage_drift(r.durations, profile.stages, r.idle_before, r.sends_in_actions) for r in runs]
    robot_drift = {k: float(np.mean([d[k] for d in drifts])) for k in ROBOT_STAGES if all(k in d for d in drifts)}
    retimed = predict(pipeline, params, at_run_speed(profile, robot_drift), batching, at, n, execute, network, seeds)
    checks = []
    for i, (run, path) in enumerate(zip(runs, run_logs)):
        p = with_saliency(pipeline, params, run, path.parent)
        replay = simulate(pipeline, replay_profile(run, profile), run.actions, 0, p, execute=execute)
        checks.append(
            RobotCheck(
                i,
                str(path),
                at[i],
                run.metrics(),
                replay.metrics,
                [f.robots[i].metrics for f in predicted],
                drift=drifts[i],
                at_robot_speed=[f.robots[i].metrics for f in retimed],
                faults=[f["what"] for f in run.faults],
            )
        )
    link = getattr(network, "id", network)
    return FleetCheck(label, pipeline, batching, link, checks, predicted_from=profile.name)


def batch_stats(server_log, t0_ns: int, t1_ns: int) -> dict:
    """The server's work between `t0_ns` and `t1_ns`: per kind of pass (its `batch` records),
    the iterations, the mean and largest number of members and the share of that time they
    ran; and `lane_busy`, the share of that time any model span ran (FIFO servers too)."""
    out: dict = {}
    spans = []
    wall = max(1, t1_ns - t0_ns)
    for r in logs.read(server_log):
        if r.get("kind") == "span" and r.get("stage") in ("vision", "observe", "predictor", "generate"):
            if t0_ns <= int(r["t0_ns"]) <= t1_ns:
                spans.append((int(r["t0_ns"]), int(r["t1_ns"])))
        if r.get("kind") != "batch" or not t0_ns <= int(r["t0_ns"]) <= t1_ns:
            continue
        s = out.setdefault(r["pass"], {"iterations": 0, "members": 0, "largest": 0, "busy_ns": 0})
        s["iterations"] += 1
        s["members"] += int(r["size"])
        s["largest"] = max(s["largest"], int(r["size"]))
        s["busy_ns"] += int(r["t1_ns"]) - int(r["t0_ns"])
    stats = {
        k: {
            "iterations": s["iterations"],
            "mean_size": s["members"] / s["iterations"],
            "largest": s["largest"],
            "busy_share": s["busy_ns"] / wall,
        }
        for k, s in sorted(out.items())
    }
    return {**stats, "lane_busy": _union(spans) / wall} if spans else stats


def _union(spans: list[tuple[int, int]]) -> int:
    """The time covered by `spans` (they may overlap: a batch's members share its times)."""
    total, end = 0, None
    for a, b in sorted(spans):
        if end is None or a > end:
            total += b - a
            end = b
        elif b > end:
            total += b - end
            end = b
    return total
