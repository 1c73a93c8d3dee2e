"""`vlatime fleet`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, List, Optional

import typer

from vlatime.cli.app import app
from vlatime.cli.options import DeterministicOpt, NetworkOpt, ProfileOpt, SetOpt, parse_sets

#: `vlatime.fleet.study.DEFAULT_ACTIONS`, repeated so that --help needs no simulator import.
DEFAULT_ACTIONS = 2000

Opt = typer.Option
RobotsOpt = Annotated[str, Opt("--robots", "-r", metavar="N|LO..HI|A,B", help="fleet sizes: 4, 1..16 or 1,2,4,8")]
PipelineOpt = Annotated[
    str,
    Opt(
        "--pipeline",
        "-p",
        metavar="NAME[:COUNT][@HZ],...",
        help="each robot's pipeline: groups dealt in order, over again (afm+aeo:4,sync:2; sync@30 runs at 30 Hz)",
    ),
]
HzOpt = Annotated[
    Optional[float],
    Opt("--control-hz", help="every robot's control rate (default: the profile's, else 20 Hz): deadlines, period"),
]
ExecuteOpt = Annotated[
    str, Opt("--execute", help="measured: the profile's execute time; period: the control grid; paced: openpi's loop")
]
BatchingOpt = Annotated[
    Optional[List[str]],
    Opt(
        "--batching",
        "-b",
        metavar="POLICY",
        help="fifo, static:B:TIMEOUT_MS or continuous[:B]; several (commas, or repeated): a line each",
    ),
]
BatchCostOpt = Annotated[
    str,
    Opt(
        "--batch-cost",
        help="measured: the profile's batch curves; serial: B passes one after another; flat: one pass",
    ),
]
StaggerOpt = Annotated[
    str, Opt("--stagger", metavar="MS|random", help="robot i starts at i x MS, or at random in its first period")
]
TargetOpt = Annotated[
    Optional[List[str]],
    Opt("--target", metavar="EXPR", help="what every robot must meet, e.g. 'T_halt_ms<=50' (repeatable): capacity"),
]
ActionsOpt = Annotated[int, Opt("--actions", "-n", help="actions each robot executes per run")]
SeedsOpt = Annotated[
    str, Opt("--seeds", metavar="N|SEEDS", help="N seeds (0..N-1), or the seeds listed: 3,7 or 10..19")
]
FormatOpt = Annotated[str, Opt("--format", "-f", help="table, json or csv (one row per run)")]
PlotOpt = Annotated[
    Optional[Path],
    Opt("--plot", metavar="FILE", help="T_action, T_halt, deadline misses and utilisation against robots"),
]
OutOpt = Annotated[
    Optional[Path], Opt("--out", "-o", metavar="FILE.parquet", help="write one row per robot per run to Parquet")
]


RobotCoresOpt = Annotated[
    Optional[int],
    Opt(
        "--robot-cores",
        metavar="K",
        help="the robots' env.steps share K cores (a bench running every robot on one computer); "
        "default: a computer per robot",
    ),
]


DeviceOpt = Annotated[
    Optional[str],
    Opt(
        "--device",
        metavar="A,B",
        help="what-if devices (vlatime whatif --list-devices): the same fleets on each one's predicted profile "
        "and batch curves, derived from --profile; prints the capacity table per device (needs --target)",
    ),
]


@app.command("fleet")
def fleet_command(
    pipeline: PipelineOpt,
    robots: RobotsOpt = "1..16",
    profile: ProfileOpt = None,
    control_hz: HzOpt = None,
    execute: ExecuteOpt = "measured",
    batching: BatchingOpt = None,
    batch_cost: BatchCostOpt = "measured",
    stagger: StaggerOpt = "0",
    target: TargetOpt = None,
    actions: ActionsOpt = DEFAULT_ACTIONS,
    seeds: SeedsOpt = "1",
    set_: SetOpt = None,
    deterministic: DeterministicOpt = False,
    fmt: FormatOpt = "table",
    plot: PlotOpt = None,
    out: OutOpt = None,
    network: NetworkOpt = None,
    robot_cores: RobotCoresOpt = None,
    device: DeviceOpt = None,
) -> None:
    """Many robots on one policy server: T_action, T_halt, deadline misses, queueing and the capacity per batching."""
    from vlatime.commands.fleet import FleetRequest, fleet_text

    req = FleetRequest(
        pipeline,
        robots,
        profile,
        control_hz,
        execute,
        tuple(batching or ["fifo"]),
        batch_cost,
        stagger,
        tuple(target or ()),
        actions,
        seeds,
        parse_sets(set_),
        deterministic,
        fmt,
        plot,
        out,
        network,
        robot_cores,
        device,
    )
    typer.echo(fleet_text(req), nl=False)
