"""`vlatime profile`: measure real policy components into a profile file."""

from __future__ import annotations

from typing import Optional

import typer

from vlatime.cli.app import app


@app.command("profile")
def profile_command(
    model: Optional[str] = typer.Option(None, "--model", help="pi05 or smolvla (required unless --server)"),
    preset: str = typer.Option("full", "--preset", help="full (real sizes), small or tiny"),
    device: str = typer.Option("auto", "--device", help="auto, cpu or cuda"),
    dtype: str = typer.Option(
        "auto", "--dtype", help="auto (bf16 on CUDA and on CPUs with native bf16, else fp32), bf16 or fp32"
    ),
    samples: int = typer.Option(10, "--samples", help="timed samples per stage"),
    warmup: int = typer.Option(2, "--warmup", help="warm-up runs per stage, reported apart"),
    threads: Optional[int] = typer.Option(None, "--threads", help="torch CPU threads (default: torch's choice)"),
    stages: Optional[str] = typer.Option(None, "--stages", help="comma-separated stages to time (default: all)"),
    env: str = typer.Option(
        "none",
        "--env",
        help="lift: time robosuite Lift for execute and capture cameras (with --server: a served profile); none",
    ),
    pattern: str = typer.Option(
        "chunk",
        "--pattern",
        help="with --server and --env lift: the message pattern to measure, chunk (one reply per chunk) or stream",
    ),
    out: Optional[str] = typer.Option(
        None, "--out", help="output path (default profiles/<model>-<preset>-<device>.json)"
    ),
    describe: bool = typer.Option(False, "--describe", help="print parameter and token counts; build nothing"),
    fmt: str = typer.Option("table", "--format", help="table or json"),
    server: Optional[str] = typer.Option(
        None,
        "--server",
        help="profile a running openpi-compatible policy server at this ws://HOST:PORT instead of building a model",
    ),
    cameras: str = typer.Option(
        "render",
        "--cameras",
        help="with --env lift: render the cameras in observe, or fixed frames (as vlatime validate's client sends)",
    ),
    batch: Optional[str] = typer.Option(
        None, "--batch", help="also time each model stage over batches of these sizes, e.g. 1,2,4,8 or 1..8"
    ),
) -> None:
    """Time observe, expert steps, RTC guided step, predictor and execute on real components (or a live server)."""
    from vlatime.commands.profile import profile_main

    profile_main(
        model=model,
        preset=preset,
        device=device,
        dtype=dtype,
        samples=samples,
        warmup=warmup,
        threads=threads,
        stages=stages,
        env=env,
        out=out,
        describe=describe,
        fmt=fmt,
        server=server,
        cameras=cameras,
        pattern=pattern,
        batch=batch,
    )
