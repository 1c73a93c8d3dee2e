"""`vlatime serve`: a real policy server (openpi's websocket protocol, extended)."""

from __future__ import annotations

from typing import Optional

import typer

from vlatime.cli.app import app


@app.command("serve")
def serve_command(
    model: str = typer.Option(..., "--model", help="pi05 or smolvla"),
    preset: str = typer.Option("small", "--preset", help="full (real sizes), small or tiny"),
    port: int = typer.Option(8000, "--port", help="TCP port to listen on (0: any free port)"),
    host: str = typer.Option("127.0.0.1", "--host", help="address to listen on"),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda"),
    dtype: str = typer.Option(
        "auto", "--dtype", help="auto (bf16 on CUDA and on CPUs with native bf16, else fp32), bf16 or fp32"
    ),
    cores: Optional[str] = typer.Option(None, "--cores", help="pin to these CPU cores, e.g. 1 or 0,1 or 0-3"),
    threads: Optional[int] = typer.Option(None, "--threads", help="torch and BLAS threads (default: torch's choice)"),
    log: Optional[str] = typer.Option(None, "--log", help="append every span to this JSON Lines log"),
    lanes: str = typer.Option("shared", "--lanes", help="shared (one accelerator lane) or per-stage"),
    seed: int = typer.Option(0, "--seed", help="seed of the random weights"),
    batching: str = typer.Option(
        "fifo",
        "--batching",
        help="fifo (one piece at a time), static:B:TIMEOUT_MS or continuous[:B] (batch pieces of one kind across "
        "connections)",
    ),
    max_frame_mb: Optional[float] = typer.Option(None, "--max-frame-mb", help="largest request frame, MiB [8]"),
    max_image_side: Optional[int] = typer.Option(
        None, "--max-image-side", help="largest camera frame side, pixels [1024]"
    ),
    max_sessions: Optional[int] = typer.Option(None, "--max-sessions", help="mailbox sessions alive at once [64]"),
    session_idle_s: Optional[float] = typer.Option(
        None, "--session-idle-s", help="a session unused this long may be dropped, s [300]"
    ),
    max_connections: Optional[int] = typer.Option(None, "--max-connections", help="open connections [64]"),
    idle_timeout_s: Optional[float] = typer.Option(
        None, "--idle-timeout-s", help="close a connection silent this long, s [120]"
    ),
    max_steps: Optional[int] = typer.Option(None, "--max-steps", help="largest vlatime/steps of a request [50]"),
    max_h: Optional[int] = typer.Option(None, "--max-h", help="largest vlatime/h of a stream [100]"),
    max_latency_ms: Optional[float] = typer.Option(
        None, "--max-latency-ms", help="largest vlatime/inference_latency_ms [1000]"
    ),
) -> None:
    """Serve a policy with random weights over openpi's websocket protocol until interrupted.

    Every limit a client meets is an option (docs/security.md)."""
    from vlatime.runtime.server.serve import serve_main

    serve_main(
        model=model,
        preset=preset,
        port=port,
        host=host,
        device=device,
        dtype=dtype,
        cores=cores,
        threads=threads,
        log=log,
        lanes=lanes,
        seed=seed,
        batching=batching,
        max_frame_mb=max_frame_mb,
        max_image_side=max_image_side,
        max_sessions=max_sessions,
        session_idle_s=session_idle_s,
        max_connections=max_connections,
        idle_timeout_s=idle_timeout_s,
        max_steps=max_steps,
        max_h=max_h,
        max_latency_ms=max_latency_ms,
    )
