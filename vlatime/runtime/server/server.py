"""The policy server's connections: openpi's websocket protocol, extended.

`PolicyServer.handle` runs one connection (websockets' sync server gives each
its own thread; its I/O thread keeps answering keepalive pings while a job
runs). It sends the metadata frame, then answers one request at a time, in
order, so a connection is sequential as StreamingVLA's server is: the next
request waits in the socket until every frame of the current one is sent.
A bad or malformed request is answered with one text frame,
`"error: ..."`, and the connection keeps serving (openpi closes it instead).
Frames are decoded by `vlatime.runtime.server.decode`, never by openpi-client's
unpacker (which trusts the sender's dtypes), and every bound a client meets is
in `vlatime.runtime.server.limits`; a refusal is one `refused` line in the log and
on stderr. A request with only LIBERO keys gets openpi's plain reply, nothing but
`actions` and `server_timing`; vlatime's requests also get their
observation id, spans and server stamps (`vlatime.transport.protocol`; docs/wire.md).
"""

from __future__ import annotations

import itertools
import os
import queue
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Optional

from vlatime import __version__
from vlatime.runtime.logs import LogFile
from vlatime.runtime.server.batched_jobs import jobs_for
from vlatime.runtime.server.decode import unpack
from vlatime.runtime.server.lane import LaneClosed, Lanes, Spans
from vlatime.runtime.server.limits import Limits
from vlatime.runtime.server.requests import Refused, Request, RequestError, parse
from vlatime.runtime.server.sessions import Sessions

PROTOCOLS = ["chunk", "stream", "mailbox"]
_END = object()


class ClientGone(Exception):
    """The client closed its connection while the server was answering it."""


@dataclass
class Reply:
    """Where and how to answer one request."""

    ws: Any
    packer: Any
    conn: int
    req: Request
    spans: Spans
    recv_ns: int

    def send(self, payload: dict, spans: Optional[list] = None) -> None:
        """Send one reply frame. Without a `server_timing` in `payload`, its
        `infer_ms` is the time from the request's arrival to now, the frame
        being ready; `spans` are the frame's own (default: all not yet sent)."""
        from websockets.exceptions import ConnectionClosed

        payload.setdefault("server_timing", {"infer_ms": (time.monotonic_ns() - self.recv_ns) / 1e6})
        if not self.req.plain:
            # The request's own id comes back (a get_actions asks under an id of its own and names
            # the observation it ran in `vlatime/taken`).
            payload["vlatime/obs"] = self.req.obs
            payload["vlatime/spans"] = self.spans.take() if spans is None else spans
            payload["vlatime/recv_ns"] = self.recv_ns
            payload["vlatime/sent_ns"] = t = time.monotonic_ns()
        else:
            t = time.monotonic_ns()
        try:
            self.ws.send(self.packer.pack(payload))
        except ConnectionClosed:
            raise ClientGone() from None
        # A frame cannot carry the end of its own sending: send spans are in the log only.
        self.spans.log.span("send", t, time.monotonic_ns(), obs=self.spans.obs, job=self.spans.job, conn=self.conn)


def _gone(ws) -> bool:
    from websockets.protocol import State

    return ws.state in (State.CLOSING, State.CLOSED)


class PolicyServer:
    """A built policy behind the protocol: jobs on lanes (FIFO `Lanes`, or batching
    `BatchLanes`), mailboxes per session."""

    def __init__(self, policy, lanes: Lanes, log: LogFile, metadata: dict[str, Any], limits: Limits = Limits()):
        self.policy, self.lanes, self.log, self.limits = policy, lanes, log, limits
        self.jobs = jobs_for(policy, lanes)
        self.sessions = Sessions(limits.max_sessions, limits.session_idle_s)
        self._slots = threading.BoundedSemaphore(limits.max_connections)
        self.metadata = {
            "server": "vlatime",
            "version": __version__,
            "model": policy.spec.model,
            "preset": policy.spec.preset,
            "chunk": policy.spec.chunk,
            "action_dim": self.jobs.action_dim,
            "denoise_steps": policy.spec.denoise_steps,
            "protocols": PROTOCOLS,
            "pid": os.getpid(),
            "clock": "monotonic_ns",
            "lanes": lanes.mode,
            # only a batching server says so: a FIFO one's frames stay as they were
            **({"batching": lanes.batching.label} if hasattr(lanes, "batching") else {}),
            **metadata,
        }
        self.stopping = threading.Event()
        self._conn_ids = itertools.count()

    # -- one connection -----------------------------------------------------------------
    def handle(self, ws) -> None:
        """Serve one connection until the client leaves, idles past
        `idle_timeout_s` or the server stops; past `max_connections` open
        ones, close it at once with 1013 (try again later)."""
        conn = next(self._conn_ids)
        if not self._slots.acquire(blocking=False):
            self.refuse(conn, f"connection {conn}: {self.limits.max_connections} are open (--max-connections)")
            ws.close(1013, "too many connections")
            return
        try:
            self._serve(ws, conn)
        finally:
            self._slots.release()

    def _serve(self, ws, conn: int) -> None:
        from openpi_client import msgpack_numpy
        from websockets.exceptions import ConnectionClosed

        packer = msgpack_numpy.Packer()
        self.log.event("connect", f"connection {conn}", conn=conn)
        try:
            ws.send(packer.pack(self.metadata))
            while not self.stopping.is_set():
                try:
                    message = ws.recv(timeout=self.limits.idle_timeout_s)
                except TimeoutError:
                    self.refuse(
                        conn, f"connection {conn} idle for {self.limits.idle_timeout_s:g} s (--idle-timeout-s): closed"
                    )
                    ws.close(1000, "idle")
                    break
                recv_ns = time.monotonic_ns()
                try:
                    self.answer(ws, packer, conn, message, recv_ns)
                except RequestError as e:
                    self._error(ws, conn, str(e), refused=isinstance(e, Refused))
                except ClientGone as e:
                    self.log.event("fault", " ".join(["client disconnected while being answered", *e.args]), conn=conn)
                    break
                except LaneClosed:
                    self._error(ws, conn, "the server is stopping")
                    break
                except Exception as e:  # a bug: say so on the wire and in the log, keep serving
                    self.log.event("error", traceback.format_exc(), conn=conn)
                    self._error(ws, conn, f"internal error: {type(e).__name__}: {e}")
        except ConnectionClosed as e:
            if e.sent is not None and e.sent.code == 1009:
                self.refuse(
                    conn, f"connection {conn}: a frame over {self.limits.max_frame_mb:g} MiB (--max-frame-mb): closed"
                )
        self.log.event("disconnect", f"connection {conn}", conn=conn)

    def refuse(self, conn: int, what: str) -> None:
        """One line for a refusal, in the log and on stderr."""
        self.log.event("refused", what, conn=conn)
        print(f"vlatime serve: refused: {what}", file=sys.stderr, flush=True)

    def _error(self, ws, conn: int, message: str, refused: bool = False) -> None:
        from websockets.exceptions import ConnectionClosed

        line = "error: " + " ".join(message.split())
        if refused:
            self.refuse(conn, line)
        else:
            self.log.event("error", line, conn=conn)
        try:
            ws.send(line)
        except ConnectionClosed:
            pass

    def answer(self, ws, packer, conn: int, message: Any, recv_ns: int) -> None:
        """Decode, check and run one request, sending its reply frame(s)."""
        if isinstance(message, str):
            raise RequestError("expected a binary msgpack frame, got a text frame")
        req = parse(unpack(message), self.policy.spec.chunk, self.policy.spec.action_dim, self.limits)
        spans = Spans(self.log, conn, req.job, req.obs)
        spans.add("recv", recv_ns, time.monotonic_ns())
        reply = Reply(ws, packer, conn, req, spans, recv_ns)
        if req.job in ("chunk", "guided_chunk"):
            reply.send(getattr(self.jobs, req.job)(req, spans))
        elif req.job == "stream":
            self._stream(reply)
        elif req.job == "post":
            reply.send({"vlatime/accepted": self.sessions[req.session].post(req)})
        else:
            self._get_actions(reply, ws)

    # -- the jobs that wait -------------------------------------------------------------
    def _stream(self, reply: Reply) -> None:
        """Run the stream beside this thread and send each frame as it comes;
        if the client leaves, tell the generation to stop and drain it.

        A frame's spans are taken, and its readiness stamped, on the lane as
        it is emitted, so each frame carries its own spans only; its
        `infer_ms` runs from the previous frame's readiness (the first: from
        the request's arrival), as StreamingVLA's per-frame timing."""
        outbox: queue.Queue = queue.Queue()
        cancelled = threading.Event()
        spans = reply.spans

        def run():
            try:
                self.jobs.stream(
                    reply.req, spans, lambda f: outbox.put((time.monotonic_ns(), spans.take(), f)), cancelled.is_set
                )
            except BaseException as e:
                outbox.put(e)
            finally:
                outbox.put(_END)

        threading.Thread(target=run, name=f"stream-{reply.conn}", daemon=True).start()
        last, sent, error = reply.recv_ns, 0, None
        while (item := outbox.get()) is not _END:
            if isinstance(item, BaseException):
                error = item
                continue
            ready, frame_spans, frame = item
            frame["server_timing"] = {"infer_ms": (ready - last) / 1e6}
            last = ready
            if cancelled.is_set():
                continue
            try:
                reply.send(frame, frame_spans)
                sent += 1
            except ClientGone:
                cancelled.set()
        if error is not None:
            raise error
        if cancelled.is_set():
            raise ClientGone(f"mid-stream, after {sent} of its frames")

    def _get_actions(self, reply: Reply, ws) -> None:
        """lerobot's GetActions: wait for an observation in this session's
        mailbox, take it, run it as a chunk, and answer no sooner than
        `inference_latency_ms` after this request arrived."""
        req = reply.req
        taken = self.sessions[req.session].take(
            lambda: self.stopping.is_set() or _gone(ws), timeout_s=self.limits.idle_timeout_s
        )
        if taken is None:
            raise ClientGone("(server stopping)" if self.stopping.is_set() else "while waiting for an observation")
        work = taken.request
        if req.steps is not None:
            work.steps = req.steps
        spans = reply.spans
        spans.obs, spans.job = taken.obs, "get_actions"
        start = time.monotonic_ns()
        payload = self.jobs.chunk(work, spans)
        payload["server_timing"] = {"infer_ms": (time.monotonic_ns() - start) / 1e6}
        payload["vlatime/timestep"] = taken.timestep
        payload["vlatime/taken"] = taken.obs
        pad_s = (reply.recv_ns + req.inference_latency_ms * 1e6 - time.monotonic_ns()) / 1e9
        if pad_s > 0 and self.stopping.wait(pad_s):
            # lerobot's floor on the reply time, measured from the request's arrival; a stop cuts it short.
            raise ClientGone("(server stopping)")
        reply.send(payload)
