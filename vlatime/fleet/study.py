"""`fleet()`: fleets of every size asked for, under every batching policy, at every seed; and the capacity.

This is the library call behind `vlatime fleet`. It checks every argument
before the first run, simulates each (batching, size, seed), and answers the
capacity question: for each policy, the largest fleet that meets every
`--target` (each robot's mean over the seeds meets it; a fleet metric, the
fleet's mean).

Nothing here loads pandas: rows are dicts, summaries numpy (`vlatime fleet
--format json` stays on the light path); `table()` makes a DataFrame for
those who want one.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence, Union

import numpy as np

from vlatime.errors import VlatimeError
from vlatime.fleet.costs import BatchCost
from vlatime.fleet.metrics import FleetRun
from vlatime.fleet.run import (
    check_memory,
    check_robot_cores,
    mix_label,
    pass_kinds,
    plan_fleet,
    robot_links,
    simulate_fleet,
)
from vlatime.fleet.schedulers import Batching, parse_batchings
from vlatime.fleet.spec import (
    FLEET_METRICS,
    Target,
    check_hz,
    check_params,
    parse_groups,
    parse_sizes,
    parse_stagger,
    parse_target,
)
from vlatime.simulate.network import NetworkLike, load_network
from vlatime.simulate.run import ProfileLike, check_actions, check_seed, resolve_profile
from vlatime.sweep.grid import MAX_WORK, parse_seeds

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

DEFAULT_ACTIONS = 2000
#: The control rate of a robot whose profile records none (LIBERO's and openpi's examples run at 20 Hz).
DEFAULT_HZ = 20.0
#: Summary columns with a 10-90% band across seeds (what the charts draw).
BANDED = ("T_action_ms", "T_halt_ms", "deadline_misses_per_100_actions", "accelerator_utilisation", "worst.T_halt_ms")


@dataclass
class FleetStudy:
    """Every fleet run of one `fleet()` call, and the capacity under its targets."""

    runs: list[FleetRun]
    sizes: list[int]
    batchings: list[str]
    seeds: list[int]
    targets: list[Target]
    profile: str
    mix: str
    actions: int
    settings: dict = field(default_factory=dict)

    def rows(self) -> list[dict]:
        """One row per run: the fleet's numbers."""
        return [r.row() for r in self.runs]

    def robot_rows(self) -> list[dict]:
        """One row per robot per run."""
        return [
            {
                "batching": r.batching,
                "robots": r.size,
                "seed": r.seed,
                **m.row(),
                "accelerator_utilisation": r.utilisation,
            }
            for r in self.runs
            for m in r.robots
        ]

    def _runs(self, batching: str, size: int) -> list[FleetRun]:
        return [r for r in self.runs if r.batching == batching and r.size == size]

    def meets(self, batching: str, size: int) -> Optional[bool]:
        """Whether the fleet of `size` under `batching` meets every target (None: no target)."""
        if not self.targets:
            return None
        runs = self._runs(batching, size)
        for t in self.targets:
            if t.metric in FLEET_METRICS:
                ok = t.holds(float(np.mean([r.row()[t.metric] for r in runs])))
            else:
                per = np.array([[m.value(t.metric) for m in r.robots] for r in runs])
                ok = all(t.holds(float(v)) for v in per.mean(axis=0))
            if not ok:
                return False
        return True

    def capacity(self) -> dict[str, Optional[int]]:
        """Per policy, the largest fleet size meeting every target (None: none does; {} without targets)."""
        if not self.targets:
            return {}
        return {b: max((n for n in self.sizes if self.meets(b, n)), default=None) for b in self.batchings}

    def summary(self) -> list[dict]:
        """One row per (batching, size): the mean over seeds, 10-90% bands of `BANDED`, and `meets`."""
        out = []
        for b in self.batchings:
            for n in self.sizes:
                rows = [r.row() for r in self._runs(b, n)]
                s: dict[str, Any] = {"batching": b, "robots": n, "seeds": len(rows)}
                for k in rows[0]:
                    if k in ("batching", "robots", "seed", "mix"):
                        continue
                    s[k] = float(np.mean([r[k] for r in rows]))
                for k in BANDED:
                    vals = [r[k] for r in rows]
                    s[f"{k}.p10"], s[f"{k}.p90"] = (float(x) for x in np.percentile(vals, [10, 90]))
                s["meets"] = self.meets(b, n)
                out.append(s)
        return out

    def table(self) -> pd.DataFrame:
        """The per-robot rows as a DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.robot_rows())

    def notes(self) -> list[str]:
        """What the runs said, once each."""
        return list(dict.fromkeys(n for r in self.runs for n in r.notes))


def _seeds(seeds: Union[int, str, Sequence[int]]) -> list[int]:
    if isinstance(seeds, str):
        return parse_seeds(seeds)
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        return parse_seeds(str(int(seeds))) if seeds >= 1 else parse_seeds("0")
    out = [check_seed(s) for s in seeds]
    if not out or len(set(out)) != len(out):
        raise VlatimeError("seeds must be at least one seed, none repeated")
    return out


def _sizes(robots: Union[int, str, Sequence[int]]) -> list[int]:
    if isinstance(robots, (int, np.integer)) and not isinstance(robots, bool):
        return parse_sizes(str(int(robots)))
    if isinstance(robots, str):
        return parse_sizes(robots)
    return parse_sizes(",".join(str(int(r)) for r in robots))


def _check_work(sizes: Sequence[int], batchings: int, seeds: int, actions: int) -> None:
    work = sum(sizes) * batchings * seeds * actions
    if work > MAX_WORK:
        raise VlatimeError(
            f"these fleets are {work:.3g} simulated robot-actions in all, more than the {MAX_WORK:.0e} "
            "one call may take; use fewer sizes, policies, seeds or actions"
        )


def _check_plans(groups, sizes, prof, hz, execute, spacing, params, seed, link, policies, batch_cost, deterministic):
    """Every robot's parameters and rate for every size, its link, and every batch the largest
    fleet can form, before anything runs."""
    for n in sizes:
        plan_fleet(groups, n, prof, hz, execute, spacing, params, seed)
    largest = plan_fleet(groups, max(sizes), prof, hz, execute, spacing, params, seed)
    robot_links(largest, link, prof)  # smaller fleets are its first robots
    run_prof = prof.deterministic() if deterministic else prof
    for b in policies:
        BatchCost(run_prof, batch_cost).check(pass_kinds(largest, run_prof), b.largest(max(sizes)))


def fleet(
    pipeline: str = "afm+aeo",
    robots: Union[int, str, Sequence[int]] = "1..16",
    profile: ProfileLike = None,
    control_hz: Optional[float] = None,
    execute: str = "measured",
    batching: Union[str, Sequence[str]] = "fifo",
    batch_cost: str = "measured",
    stagger: Union[float, str] = 0.0,
    targets: Sequence[str] = (),
    actions: int = DEFAULT_ACTIONS,
    seeds: Union[int, str, Sequence[int]] = 1,
    params: Optional[Mapping[str, Any]] = None,
    deterministic: bool = False,
    network: NetworkLike = None,
    robot_cores: Optional[int] = None,
) -> FleetStudy:
    """Simulate fleets of each size in `robots` running `pipeline` (groups
    `NAME[:COUNT][@HZ]`, see `vlatime.fleet.spec`) on one server of `profile`,
    under each policy of `batching`, at each seed, and measure them.

    `control_hz` is every robot's control rate (unless its group names one;
    None: the profile's, else `DEFAULT_HZ`): its control period for
    `execute` period or paced, and the rate deadline misses are counted at. `stagger` spaces the robots' starts (ms, or
    'random'); `targets` ('T_halt_ms<=50', ...) decide the capacity;
    `actions` is per robot; `params` overrides each pipeline's parameters
    where it has them. `network` (a preset, a trace or link file, a
    `Link`) is the link between each robot and the server, one for all, each
    robot drawing its own messages on it (`vlatime.fleet.run.robot_links`).
    `robot_cores` puts every robot's env.steps on that many shared cores (a
    bench running its robots on one computer, `vlatime.fleet.host`); None
    gives each robot its own. Everything is checked before the first run.
    """
    groups = parse_groups(pipeline)
    sizes = _sizes(robots)
    hz = None if control_hz is None else check_hz(control_hz)
    policies: list[Batching] = parse_batchings(batching)
    spacing = parse_stagger(stagger)
    goals = [parse_target(t) for t in targets]
    actions = check_actions(actions)
    seed_list = _seeds(seeds)
    params = dict(params or {})
    check_params(groups, params)
    _check_work(sizes, len(policies), len(seed_list), actions)
    check_memory(max(sizes), actions)
    link = load_network(network)
    check_robot_cores(robot_cores)
    prof = resolve_profile(profile)
    if hz is None:
        hz = 1000.0 / prof.control_period_ms if prof.control_period_ms else DEFAULT_HZ
    mix = mix_label(groups)
    _check_plans(
        groups, sizes, prof, hz, execute, spacing, params, seed_list[0], link, policies, batch_cost, deterministic
    )
    runs = []
    for b, n, seed in itertools.product(policies, sizes, seed_list):
        plans = plan_fleet(groups, n, prof, hz, execute, spacing, params, seed)
        args = (plans, prof, b, actions, seed, deterministic, batch_cost, spacing, mix)
        runs.append(simulate_fleet(*args, network=link, robot_cores=robot_cores))
    settings = {
        "control_hz": hz,
        "execute": execute,
        "batch_cost": batch_cost,
        "stagger": "random" if spacing is None else spacing,
        "deterministic": deterministic,
        "params": params,
    }
    if link is not None:  # a study without a network reads as before there were links
        settings["network"] = link.id
    if robot_cores is not None:
        settings["robot_cores"] = robot_cores
    return FleetStudy(runs, sizes, [b.label for b in policies], seed_list, goals, prof.name, mix, actions, settings)
