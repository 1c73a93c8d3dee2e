"""`vlatime validate`: real closed-loop runs against the simulator's prediction."""

from __future__ import annotations

from typing import List, Optional

import typer

from vlatime.cli.app import app
from vlatime.cli.options import one_of


def _cores(text: str) -> list[int]:
    from vlatime.errors import VlatimeError

    try:
        return [int(c) for c in text.split(",") if c.strip()]
    except ValueError:
        raise VlatimeError(f"cores are whole numbers separated by commas, got {text!r}") from None


@app.command("validate")
def validate_command(
    pipeline: str = typer.Option("all", "--pipeline", "-p", help="'all' or pipeline names separated by commas"),
    model: str = typer.Option("pi05", "--model", help="pi05 or smolvla"),
    preset: str = typer.Option("small", "--preset", help="tiny, small or full"),
    actions: int = typer.Option(300, "--actions", "-n", help="actions each real run executes"),
    execute: str = typer.Option("measured", "--execute", help="measured (env.step back to back), period or paced"),
    profile: Optional[str] = typer.Option(
        None,
        "--profile",
        help="the in-process profile (default: measure one now); with --profile-kind served, its base",
    ),
    profile_kind: str = typer.Option(
        "served",
        "--profile-kind",
        help="predict from served profiles (each message pattern timed through the server first) or in-process",
    ),
    out: Optional[str] = typer.Option(
        None, "--out", "-o", help="report folder (default reports/validation/<model>-<preset>)"
    ),
    fault: Optional[List[str]] = typer.Option(
        None,
        "--fault",
        help="inject a fault: server-restart@N, slow-step@N:MSms, drop-reply@N, malformed@N (repeatable)",
    ),
    seeds: int = typer.Option(20, "--seeds", help="seeds of the prediction's range"),
    server_cores: str = typer.Option("1", "--server-cores", help="cores the policy server is pinned to"),
    client_cores: str = typer.Option("0", "--client-cores", help="cores the robot client is pinned to"),
    fmt: str = typer.Option("table", "--format", "-f", help="table or json"),
    dtype: str = typer.Option(
        "auto",
        "--dtype",
        help="auto (the profile's; measuring one: bf16 on CPUs with native bf16, else fp32), bf16 or fp32",
    ),
    robots: Optional[str] = typer.Option(
        None, "--robots", help="run fleets of this many robot clients at once, e.g. 4 or 1,2,4 (one server)"
    ),
    batching: Optional[str] = typer.Option(
        None,
        "--batching",
        help="with --robots: the server's batching policies, e.g. fifo,continuous or static:4:10 [fifo,continuous]",
    ),
    network: Optional[str] = typer.Option(
        None, "--network", help="with --robots: route every frame through a network emulator as this preset"
    ),
) -> None:
    """Run every pipeline for real (vlatime serve + a robosuite client) and compare with replay and prediction."""
    from vlatime.commands.validate import validate
    from vlatime.errors import Terminated
    from vlatime.report.text import validation as render

    one_of("--format", fmt, ("table", "json"))
    one_of("--execute", execute, ("measured", "period", "paced"))
    one_of("--profile-kind", profile_kind, ("served", "in-process"))
    if robots is not None or batching is not None or network is not None:
        return _fleets(fmt, fault, **{k: v for k, v in locals().items() if k in _FLEET_SETTINGS})
    try:
        v = validate(
            pipeline,
            model=model,
            preset=preset,
            actions=actions,
            execute=execute,
            profile=profile,
            out=out,
            faults=fault or (),
            seeds=seeds,
            server_cores=_cores(server_cores),
            client_cores=_cores(client_cores),
            progress=lambda label: typer.echo(f"running {label} ...", err=True),
            dtype=dtype,
            profile_kind=profile_kind,
        )
    except Terminated:  # typer would report any KeyboardInterrupt as Ctrl-C's 130
        raise typer.Exit(Terminated.exit_code) from None
    typer.echo(render(v, fmt), nl=False)


#: What `vlatime validate --robots` passes on to the fleets (`vlatime.validate.fleet.validate_fleet`).
_FLEET_SETTINGS = (
    "pipeline",
    "robots",
    "batching",
    "network",
    "model",
    "preset",
    "actions",
    "execute",
    "profile",
    "out",
    "seeds",
    "server_cores",
    "client_cores",
    "dtype",
    "profile_kind",
)


def _fleets(fmt: str, fault, pipeline: str, robots, batching, network, **settings) -> None:
    """`vlatime validate --robots`: the fleets, their report, their summary."""
    from vlatime.commands.validate import validate_fleet
    from vlatime.errors import Terminated, VlatimeError
    from vlatime.report.text import fleet_validation as render

    if robots is None:
        raise VlatimeError("--batching and --network set up a fleet: give them with --robots N")
    if fault:
        raise VlatimeError("--fault injects into one robot's run: give it without --robots")
    for key in ("server_cores", "client_cores"):
        settings[key] = _cores(settings[key])
    try:
        v = validate_fleet(
            pipeline,
            robots,
            "fifo,continuous" if batching is None else batching,
            network,
            progress=lambda label: typer.echo(f"running {label} ...", err=True),
            **settings,
        )
    except Terminated:
        raise typer.Exit(Terminated.exit_code) from None
    typer.echo(render(v, fmt), nl=False)
