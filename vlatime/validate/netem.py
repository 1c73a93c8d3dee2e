"""A network emulator between robot clients and the policy server: a websocket proxy.

`vlatime validate --robots N --network PRESET` points every robot client
at this proxy instead of the server. For each client connection it opens
one to the server and forwards every frame, in both directions, after the
time the link (`vlatime.simulate.network.Link`) gives that frame: per
frame, `Link.delay(its bytes, rng, direction)` (the link's latency, the
frame over the direction's bandwidth, a stall where one hits), or a drop
where the link loses it. A dropped frame is not forwarded: the client's
watchdog resends what got no reply, as it would over a real link that
loses messages (`vlatime.runtime.client.remote`).

Frames of one connection and direction leave in the order they came, as a
TCP connection delivers them: a frame is forwarded at its arrival plus its
delay, or when the frame before it was, whichever is later. Each direction
has a thread that waits until a frame is due and then sends it: the wait
is the emulated network's time, not a stand-in for any computation.

Every frame is one line of the proxy's log: `{"kind": "frame", "conn",
"dir" (up: robot to server, down: server to robot), "bytes", "t_in_ns",
"t_out_ns", "delay_ms", "dropped"}` after a header naming the link.
`GET /healthz` answers 200 once it listens.

`python -m vlatime.validate.netem '{"port": P, "upstream": "ws://HOST:PORT",
"network": PRESET, "log": FILE, "seed": S}'` runs it in a process of its own
(`command`; `vlatime validate` starts it so, pinned to the robots' cores).
"""

from __future__ import annotations

import http
import itertools
import queue
import signal
import sys
import threading
import time
from typing import Optional

import numpy as np

from vlatime.runtime.logs import LogFile
from vlatime.simulate.network import Link, load_network

_END = object()


class _Direction:
    """One direction of one connection: frames in, each sent on once it is due."""

    def __init__(self, proxy: Proxy, conn: int, name: str, target, rng: np.random.Generator) -> None:
        self.proxy, self.conn, self.name, self.target, self.rng = proxy, conn, name, target, rng
        self._queue: queue.Queue = queue.Queue()
        self._last_due = 0
        self._thread = threading.Thread(target=self._send, name=f"netem-{conn}-{name}", daemon=True)
        self._thread.start()

    def put(self, frame) -> None:
        """A frame that just arrived: dropped, or queued until it is due."""
        t_in = time.monotonic_ns()
        size = len(frame.encode() if isinstance(frame, str) else frame)
        delay = self.proxy.link.delay(size, self.rng, self.name)
        record = {"kind": "frame", "conn": self.conn, "dir": self.name, "bytes": size, "t_in_ns": t_in}
        if delay is None:
            self.proxy.log.write({**record, "t_out_ns": None, "delay_ms": None, "dropped": True})
            return
        due = max(t_in + int(delay * 1e6), self._last_due)
        self._last_due = due
        self._queue.put((due, frame, record, delay))

    def close(self) -> None:
        self._queue.put(_END)

    def _send(self) -> None:
        from websockets.exceptions import ConnectionClosed

        while (item := self._queue.get()) is not _END:
            due, frame, record, delay = item
            wait = (due - time.monotonic_ns()) / 1e9
            if wait > 0:
                time.sleep(wait)  # the link's time on this frame
            try:
                self.target.send(frame)
            except ConnectionClosed:
                return
            self.proxy.log.write({**record, "t_out_ns": time.monotonic_ns(), "delay_ms": delay, "dropped": False})


class Proxy:
    """The emulator's connections (see the module docstring)."""

    def __init__(self, upstream: str, link: Link, log: LogFile, seed: int = 0) -> None:
        self.upstream, self.link, self.log, self.seed = upstream, link, log, seed
        self._conns = itertools.count()

    def handle(self, client) -> None:
        """Forward one client connection to a connection of its own to the server."""
        from websockets.sync.client import connect

        conn = next(self._conns)
        try:
            server = connect(self.upstream, compression=None, max_size=None, open_timeout=30)
        except (OSError, TimeoutError) as e:
            self.log.event("error", f"connection {conn}: the server at {self.upstream} is not reachable: {e}")
            client.close(1011, "upstream unreachable")
            return
        rng = lambda k: np.random.default_rng([self.seed, conn, k])  # noqa: E731
        up = _Direction(self, conn, "up", server, rng(0))
        down = _Direction(self, conn, "down", client, rng(1))
        self.log.event("connect", f"connection {conn}", conn=conn)
        reader = threading.Thread(target=_pump, args=(server, down), name=f"netem-{conn}-read", daemon=True)
        reader.start()
        _pump(client, up)
        server.close()
        reader.join(5.0)
        self.log.event("disconnect", f"connection {conn}", conn=conn)


def _pump(source, direction: _Direction) -> None:
    """Every frame from `source` into `direction`, until `source` closes."""
    try:
        for frame in source:
            direction.put(frame)
    except Exception:  # the connection dropped: the other side is closed below
        pass
    direction.close()
    try:
        direction.target.close()
    except Exception:
        pass


def _health(connection, request):
    if request.path == "/healthz":
        return connection.respond(http.HTTPStatus.OK, "OK\n")
    return None


def serve(port: int, upstream: str, network, log: Optional[str] = None, seed: int = 0, host: str = "127.0.0.1"):
    """Listen on host:port and forward to `upstream` over the link `network` (a preset, a
    trace, a link file, a `Link` or its JSON fields) until SIGTERM or SIGINT."""
    from websockets.sync.server import serve as ws_serve

    link = Link.model_validate(network) if isinstance(network, dict) else load_network(network)
    log_file = LogFile(log)
    log_file.header("netem", link=link.model_dump(mode="json"), upstream=upstream, port=port, seed=seed)
    proxy = Proxy(upstream, link, log_file, seed)
    with ws_serve(proxy.handle, host, port, compression=None, max_size=None, process_request=_health) as server:
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        threading.Thread(target=server.serve_forever, name="netem", daemon=True).start()
        print(f"vlatime netem: {link.id} on ws://{host}:{port} -> {upstream}", flush=True)
        stop.wait()
        server.shutdown()
    log_file.close()


def command(port: int, upstream: str, link: Link, log: Optional[str] = None, seed: int = 0) -> list[str]:
    """The emulator's command line, in a process of its own (see the module docstring)."""
    from vlatime import entry

    kwargs = dict(port=port, upstream=upstream, network=link.model_dump(mode="json"), log=log, seed=seed)
    return [sys.executable, "-m", "vlatime.validate.netem", *entry.argv(**kwargs)]


if __name__ == "__main__":  # pragma: no cover - the process vlatime validate starts
    from vlatime.entry import main

    main(serve)
