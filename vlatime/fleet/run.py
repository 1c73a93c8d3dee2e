"""`simulate_fleet()`: one fleet, simulated once; `plan_fleet()`: its robots, checked.

The checks are the boundary: every pipeline name, parameter, rate, start and
batching is checked here, and the simulation trusts what it is given.
"""

from __future__ import annotations

from typing import Any, Mapping, Optional, Sequence

from vlatime.errors import VlatimeError
from vlatime.fleet.closed_form import fleet_closed_form
from vlatime.fleet.costs import BatchCost
from vlatime.fleet.metrics import FleetRun, fleet_run
from vlatime.fleet.schedulers import Batching
from vlatime.fleet.spec import Group, RobotPlan, deal, group_params, offsets
from vlatime.fleet.world import FleetWorld
from vlatime.profile.schema import Profile
from vlatime.simulate.closed_form import robot_stages_note
from vlatime.simulate.network import NetworkLike, NetworkRun, for_run, load_network, network_note
from vlatime.simulate.pipelines import PIPELINES
from vlatime.simulate.run import MAX_ACTIONS, resolve_execution, resolve_params


def check_memory(robots: int, actions: int) -> None:
    """Fail unless one run of `robots` robots x `actions` actions fits in memory (`MAX_ACTIONS` in all)."""
    if robots * actions > MAX_ACTIONS:
        raise VlatimeError(
            f"{robots} robots x {actions:,} actions is more than a run can hold in memory "
            f"(at most {MAX_ACTIONS:,} actions in all); use fewer actions or several seeds"
        )


def plan_fleet(
    groups: Sequence[Group],
    robots: int,
    profile: Profile,
    control_hz: float = 20.0,
    execute: str = "measured",
    stagger: Optional[float] = 0.0,
    params: Optional[Mapping[str, Any]] = None,
    seed: int = 0,
) -> list[RobotPlan]:
    """The `robots` robots the groups deal (`spec.deal`), each with its pipeline's
    parameters (those of `params` it has, and its control period), its start and
    its execution mode."""
    params = dict(params or {})
    dealt = deal(groups, robots)
    rates = [g.control_hz or control_hz for g in dealt]
    starts = offsets(stagger, [1000.0 / hz for hz in rates], seed)
    plans = []
    for i, (g, hz, start) in enumerate(zip(dealt, rates, starts)):
        p = resolve_params(g.pipeline, group_params(g.pipeline, params, 1000.0 / hz))
        plans.append(RobotPlan(i, g.pipeline, p, hz, start, resolve_execution(execute, profile, p)))
    return plans


def mix_label(groups: Sequence[Group]) -> str:
    """The fleet's groups as `--pipeline` spells them."""
    return ",".join(
        g.pipeline + (f":{g.count}" if g.count != 1 else "") + (f"@{g.control_hz:g}" if g.control_hz else "")
        for g in groups
    )


def pass_kinds(plans: Sequence[RobotPlan], profile: Profile) -> list[str]:
    """The kinds of pass every robot asks for: observe and its pipeline's generation step."""
    kinds = ["observe"]
    for p in plans:
        step = PIPELINES[p.pipeline].generation_step(profile.stages)
        if step not in kinds:
            kinds.append(step)
    return kinds


def robot_links(
    plans: Sequence[RobotPlan], network: NetworkLike, profile: Profile, deterministic: bool = False
) -> Optional[list[NetworkRun]]:
    """Each robot's link: the one `network` for every robot, its payloads those of the
    robot's own pipeline (`vlatime.simulate.network.for_run`); None without a network.
    A robot draws its link's latency, stalls and losses from its own streams (its
    engine's `transport` and `network_loss`), so no two robots share a draw."""
    link = load_network(network)
    if link is None:
        return None
    return [for_run(link, p.params, profile, deterministic) for p in plans]


#: The most cores the robots may share: more than a fleet has robots.
MAX_ROBOT_CORES = 4096


def check_robot_cores(cores) -> Optional[int]:
    """The cores the robots share (`--robot-cores`), checked: a whole number from 1 to
    `MAX_ROBOT_CORES`, or None."""
    if cores is not None and (
        isinstance(cores, bool) or not isinstance(cores, int) or not 1 <= cores <= MAX_ROBOT_CORES
    ):
        raise VlatimeError(
            f"--robot-cores: the robots' cores are a whole number from 1 to {MAX_ROBOT_CORES}, got {cores!r}"
        )
    return cores


def simulate_fleet(
    plans: Sequence[RobotPlan],
    profile: Profile,
    batching: Batching,
    actions: int = 2000,
    seed: int = 0,
    deterministic: bool = False,
    batch_cost: str = "measured",
    stagger: Optional[float] = 0.0,
    mix: str = "",
    detailed: bool = False,
    network: NetworkLike = None,
    robot_cores: Optional[int] = None,
) -> FleetRun:
    """Simulate the fleet of `plans` (see `plan_fleet`) sharing one accelerator under
    `batching` until every robot has executed `actions` actions.

    `deterministic` replaces every latency (batch curves included) by its mean,
    where the fifo closed form of identical robots holds (`stagger` is the
    starts' spacing it reads; None for random starts). `batch_cost` is how a
    batch of two or more is costed (`vlatime.fleet.costs`). `network` (a preset,
    a trace or link file, a `Link`; `vlatime.simulate.network`) puts the same link
    between each robot and the server (`robot_links`); a fleet over one has no
    closed form, as one robot over one has none. `robot_cores` puts every
    robot's env.steps on that many shared cores (`vlatime.fleet.host`: a bench
    running its robots on one computer); None gives each robot a computer of its
    own. A batch the profile cannot cost is refused before anything runs.
    """
    check_memory(len(plans), actions)
    check_robot_cores(robot_cores)
    links = robot_links(plans, network, profile, deterministic)
    run_prof = profile.deterministic() if deterministic else profile
    cost = BatchCost(run_prof, batch_cost, seed)
    cost.check(pass_kinds(plans, run_prof), batching.largest(len(plans)))
    world = FleetWorld(plans, run_prof, actions, seed, batching, cost, detailed, links, robot_cores)
    world.run()
    out = fleet_run(world, batching.label, seed, profile.name, deterministic)
    out.mix = mix
    if world.host is not None:
        out.notes.append(f"the robots' env.steps share {robot_cores} core{'s' * (robot_cores > 1)}")
    if links is not None:
        out.notes.append(network_note(links[0].link))
    elif deterministic and world.host is not None:
        out.notes.append("no closed form: the robots share cores")
    elif deterministic and robot_stages_note(run_prof.stages):
        out.notes.append(robot_stages_note(run_prof.stages))
    elif deterministic:
        cf, why = fleet_closed_form(plans, run_prof.stages, batching.policy, stagger, run_prof.accelerator_concurrent)
        out.closed_form = cf
        if cf is None:
            out.notes.append(f"no closed form: {why}")
    return out
