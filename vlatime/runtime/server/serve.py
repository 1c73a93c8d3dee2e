"""`vlatime serve`: a real policy server speaking openpi's websocket protocol.

`serve_main` checks the options, pins the process (before torch is
imported, so BLAS pools obey the thread count), builds the policy with random
weights, runs one warm-up of every job kind, and only then listens: a client
that connects finds a ready model, and `/healthz` answers 200 from the first
moment anything listens. It serves until SIGINT or SIGTERM, and stops within
`SHUTDOWN_GRACE_S` whatever is running: queued work is refused, the running
piece stops at its next step, connections are closed, and a connection still
busy after that (a client that stopped reading) is left behind by exiting.

What a client may ask of it is bounded (`vlatime.runtime.server.limits`, each limit
an option; docs/security.md).

The listening socket sets SO_REUSEADDR, so a server killed with -9 can be
restarted at once on the same port.

Nothing that loads a BLAS library (numpy, torch) is imported before `pin`:
this module imports them inside its functions.
"""

from __future__ import annotations

import http
import os
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from vlatime.checks import one_of, require, whole_number
from vlatime.components.policies.presets import MODELS, PRESET_NAMES
from vlatime.dtypes import pick_dtype
from vlatime.errors import VlatimeError
from vlatime.runtime.logs import LogFile
from vlatime.runtime.server import batching as batching_mod
from vlatime.runtime.server.batching import Batching
from vlatime.runtime.server.lane import LANE_MODES, Lanes, Spans
from vlatime.runtime.server.limits import Limits
from vlatime.runtime.server.limits import limits as check_limits
from vlatime.runtime.server.pinning import parse_cores, pin, torch_threads

DEVICES = ("cpu", "cuda")
DTYPES = ("auto", "bf16", "fp32")
SHUTDOWN_GRACE_S = 5.0
"""How long a stop waits for running work and open connections before exiting without them."""
CLOSE_TIMEOUT_S = 2.0
"""How long closing one connection waits for the client's closing handshake."""


@dataclass(frozen=True)
class ServeConfig:
    """`vlatime serve`'s options, checked: build it with `config(...)`."""

    model: str
    preset: str
    port: int
    host: str = "127.0.0.1"
    device: str = "cpu"
    dtype: str = "bf16"
    cores: Optional[tuple[int, ...]] = None
    threads: Optional[int] = None
    log: Optional[Path] = None
    lanes: str = "shared"
    seed: int = 0
    limits: Limits = Limits()
    batching: Batching = batching_mod.FIFO


def config(
    model: str,
    preset: str = "small",
    port: int | str = 8000,
    host: str = "127.0.0.1",
    device: str = "cpu",
    dtype: str = "auto",
    cores=None,
    threads: int | str | None = None,
    log=None,
    lanes: str = "shared",
    seed: int = 0,
    limits: Optional[dict] = None,
    batching: str | Batching = "fifo",
) -> ServeConfig:
    """Check every option (`limits`: `Limits` fields, None for a default);
    raises `VlatimeError` on bad input."""
    one_of("model", model, MODELS)
    one_of("preset", preset, PRESET_NAMES)
    one_of("device", device, DEVICES)
    one_of("dtype", dtype, DTYPES)
    dtype = pick_dtype(device, dtype)[0]  # no torch import: the pinning comes first
    one_of("lane mode", lanes, LANE_MODES)
    policy = batching_mod.parse(batching)
    port, threads = whole_number("--port", port), whole_number("--threads", threads)
    if not 0 <= port <= 65535:
        raise VlatimeError(f"--port must be between 0 and 65535, got {port}")
    if threads is not None and threads < 1:
        raise VlatimeError(f"--threads must be at least 1, got {threads}")
    for module, extra in (
        ("torch", "profile"),
        ("transformers", "profile"),
        ("openpi_client", "transport"),
        ("websockets", "transport"),
    ):
        require(module, extra)
    bounds = check_limits(**(limits or {}))
    return ServeConfig(
        model,
        preset,
        port,
        host,
        device,
        dtype,
        parse_cores(cores),
        threads,
        Path(log) if log is not None else None,
        lanes,
        seed,
        bounds,
        policy,
    )


def warm_up_message(spec, job: str, **extra) -> dict:
    """A request of `job` with synthetic 224 x 224 frames, for the warm-up."""
    import numpy as np

    rng = np.random.default_rng(0)
    frame = lambda: rng.integers(0, 256, (224, 224, 3), dtype=np.uint8)  # noqa: E731
    return {
        "observation/image": frame(),
        "observation/wrist_image": frame(),
        "observation/state": np.zeros(8, np.float32),
        "prompt": "warm up",
        "vlatime/job": job,
        **extra,
    }


def warm_up(server) -> float:
    """One run of every job kind (chunk, guided chunk, gated stream passing and
    declining, plain stream, a post taken by get_actions' rule), unlogged;
    returns the milliseconds it took."""
    import numpy as np

    from vlatime.runtime.server.requests import parse
    from vlatime.runtime.server.sessions import Sessions

    spec, jobs = server.policy.spec, server.jobs
    quiet = Spans(LogFile(None))
    t0 = time.monotonic()
    msg = lambda job, **kw: parse(warm_up_message(spec, job, **kw), spec.chunk, spec.action_dim)  # noqa: E731
    jobs.chunk(msg("chunk"), quiet)
    jobs.guided_chunk(
        msg(
            "guided_chunk", **{"vlatime/prev": np.zeros((spec.chunk, jobs.action_dim), np.float32), "vlatime/frozen": 1}
        ),
        quiet,
    )
    for gate in (
        {"pending_sum": np.zeros(7, np.float32), "eta": float("inf")},
        {"pending_sum": np.zeros(7, np.float32), "eta": -1.0},
        None,
    ):
        jobs.stream(msg("stream", **{"vlatime/gate": gate}), quiet, lambda frame: None, lambda: False)
    box = Sessions()["warm-up"]
    box.post(msg("post", **{"vlatime/must_go": True}))
    jobs.chunk(box.take(lambda: False).request, quiet)
    return (time.monotonic() - t0) * 1e3


def bound_socket(host: str, port: int) -> socket.socket:
    """A TCP socket bound to host:port, with SO_REUSEADDR (a restarted server
    takes the port back while the killed one's connections linger), not yet
    listening: bound first, so a taken port fails before minutes of building,
    while a client still finds nothing listening until the model is ready."""
    try:
        info = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except socket.gaierror as e:
        raise VlatimeError(f"--host {host!r} does not resolve: {e.strerror or e}") from None
    sock = socket.socket(info[0], socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(info[4])
    except OSError as e:
        sock.close()
        raise VlatimeError(f"cannot listen on {host}:{port}: {e.strerror or e}") from None
    return sock


def build(cfg: ServeConfig):
    """Pin, build the policy, open the log, warm up: a `PolicyServer` ready to listen."""
    pin(cfg.cores, cfg.threads)
    from vlatime.components import build as build_policy
    from vlatime.profile.machine import accelerator, cuda_available
    from vlatime.runtime.server.server import PolicyServer

    if cfg.device == "cuda" and not cuda_available():
        raise VlatimeError("--device cuda, but torch sees no CUDA GPU here (use --device cpu)")
    threads = torch_threads(cfg.threads)
    log = LogFile(cfg.log)
    log.header(
        "server",
        model=cfg.model,
        preset=cfg.preset,
        device=cfg.device,
        dtype=cfg.dtype,
        host=cfg.host,
        port=cfg.port,
        lanes=cfg.lanes,
        cores=list(cfg.cores) if cfg.cores else None,
        limits=vars(cfg.limits),
        **({"batching": cfg.batching.label} if cfg.batching != batching_mod.FIFO else {}),
    )
    t0 = time.monotonic()
    policy = build_policy(cfg.model, cfg.preset, cfg.device, cfg.dtype, seed=cfg.seed)
    meta = {"device": cfg.device, "dtype": cfg.dtype, "threads": threads, "accelerator": accelerator(cfg.device)}
    server = PolicyServer(policy, lanes(cfg), log, meta, cfg.limits)
    build_ms = (time.monotonic() - t0) * 1e3
    warm_ms = warm_up(server)
    log.event(
        "ready", f"built in {build_ms:.0f} ms, warmed up in {warm_ms:.0f} ms", build_ms=build_ms, warmup_ms=warm_ms
    )
    return server


def lanes(cfg: ServeConfig):
    """The accelerator lanes of `cfg`: today's FIFO lanes, or batching lanes."""
    if cfg.batching.policy == "fifo":
        return Lanes(cfg.lanes)
    from vlatime.runtime.server.batcher import BatchLanes

    return BatchLanes(cfg.batching, cfg.lanes)


def _health(connection, request):
    if request.path == "/healthz":
        return connection.respond(http.HTTPStatus.OK, "OK\n")
    return None


def listen(server, sock: socket.socket):
    """Listen on the bound `sock`: the websockets sync server (a thread per
    connection), not yet serving. A frame over the frame limit closes its
    connection with 1009 before it is read whole."""
    from websockets.sync.server import serve

    sock.listen(128)
    return serve(
        server.handle,
        sock=sock,
        compression=None,
        max_size=server.limits.max_frame_bytes,
        close_timeout=CLOSE_TIMEOUT_S,
        process_request=_health,
    )


def stop(server, ws_server, grace_s: float = SHUTDOWN_GRACE_S) -> bool:
    """Stop serving within about `grace_s`: refuse queued work and stop the
    running piece at its next step, then close every connection. Whether all
    of them ended in time (a connection thread cannot be killed)."""
    end = time.monotonic() + grace_s
    server.stopping.set()
    server.lanes.close(timeout=grace_s / 2)
    closer = threading.Thread(target=ws_server.shutdown, name="shutdown", daemon=True)
    closer.start()
    closer.join(max(0.0, end - time.monotonic()))
    return not closer.is_alive()


def serve_main(
    model: str,
    preset: str = "small",
    port: int | str = 8000,
    host: str = "127.0.0.1",
    device: str = "cpu",
    dtype: str = "auto",
    cores=None,
    threads=None,
    log=None,
    lanes: str = "shared",
    seed: int = 0,
    batching: str = "fifo",
    **limits,
) -> None:
    """Everything `vlatime serve` does: check, pin, build, warm up, listen, serve until a signal.
    `limits`: `Limits` fields (None: the default); `batching`: `vlatime.runtime.server.batching`."""
    cfg = config(model, preset, port, host, device, dtype, cores, threads, log, lanes, seed, limits, batching)
    sock = bound_socket(cfg.host, cfg.port)
    server = build(cfg)
    ws_server = listen(server, sock)
    signalled = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: signalled.set())
    worker = threading.Thread(target=ws_server.serve_forever, name="serve", daemon=True)
    worker.start()
    bound = sock.getsockname()[1]
    print(f"vlatime serve: {cfg.model} {cfg.preset} ready on ws://{cfg.host}:{bound} (pid {os.getpid()})", flush=True)
    signalled.wait()
    ended = stop(server, ws_server)
    if not ended:
        server.log.event("stop", f"connections still busy after {SHUTDOWN_GRACE_S:g} s: exiting without them")
    server.log.write(
        {
            "kind": "footer",
            "t_ns": time.monotonic_ns(),
            "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        }
    )
    server.log.close()
    if not ended:
        # Their threads are not daemons (websockets joins them): only leaving the process ends them.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
