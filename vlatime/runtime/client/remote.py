"""The policy server as the live client sees it: `SimServer`'s three
protocols, spoken to a real `vlatime serve` over websockets.

A pipeline calls the same methods with the same meaning as in simulation
(`chunk`, `stream`, `post`, `get_actions`); here each becomes a request frame
(see the wire contract in `vlatime.transport.protocol`), and the replies come
back as events on the live clock. Requests not yet answered are kept, so a
reconnect (a server killed and restarted) or a reply that never came (a fault)
sends them again; the ids in the replies make every answer count once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from vlatime.errors import VlatimeError
from vlatime.simulate.robot import Action
from vlatime.simulate.server import Mailed, Reply, StreamRequest
from vlatime.transport import protocol
from vlatime.transport.link import Link


@dataclass
class _Pending:
    """A request waiting for its answer."""

    obs: int
    link: str
    payload: dict
    event: Any = None  # fires with the answer frame (chunk, post, get_actions)
    stream: Optional[StreamRequest] = None
    next_index: int = 0  # streams: the next action frame the client expects
    sent_at: float = 0.0
    tries: int = 1
    extra: dict = field(default_factory=dict)


class LiveServer:
    """`SimServer`'s interface over the wire (see the module docstring)."""

    def __init__(self, world, uri: str, reply_timeout_ms: float = 10_000.0) -> None:
        self.world = world
        self.env = world.env
        self.uri = uri
        self.reply_timeout_ms = reply_timeout_ms
        self._pending: dict[int, _Pending] = {}
        self._links: dict[str, Link] = {}
        self.metadata: dict = {}
        self.drop_next_reply_after: Optional[int] = None  # fault: the first reply to a request sent after action N
        self._failure: Optional[str] = None

    # -- connections --------------------------------------------------------------------

    def open(self, names=("main",), timeout_s: float = 120.0) -> dict:
        for name in names:
            link = Link(
                self.uri,
                self.env.call_soon,
                self._on_frame,
                self._on_text,
                lambda status, name=name: self._on_status(name, status),
            )
            self.metadata = link.open(timeout_s)
            self._links[name] = link
        self.env.process(self._watchdog())
        return self.metadata

    def close(self) -> None:
        for link in self._links.values():
            link.close()

    def _on_status(self, name: str, status: str) -> None:
        self.world.fault(f"link {name} {status}")
        if status == "up":
            for p in list(self._pending.values()):
                if p.link == name:
                    self._resend(p, "reconnected")
        elif status == "lost":
            self._failure = f"the policy server at {self.uri} did not come back within the reconnect bound"

    def _on_text(self, text: str, t_ns: int) -> None:
        self.world.fault(f"server error frame: {text.strip()[:200]}")

    # -- sending ------------------------------------------------------------------------

    def _send(self, p: _Pending) -> None:
        p.payload[protocol.SENT_NS] = time.monotonic_ns()
        p.sent_at = self.env.now
        self._pending[p.obs] = p
        self._links[p.link].send(p.payload)  # if down, the reconnect resends it
        # Logged once written: encoding and writing it is the control thread's time (`send`).
        self.world.log_send(p.obs, p.payload, time.monotonic_ns())

    def _resend(self, p: _Pending, why: str) -> None:
        p.tries += 1
        self.world.fault(f"resend obs {p.obs} ({why}, try {p.tries})")
        self._send(p)

    def _watchdog(self):
        """Resend what has waited longer than the reply timeout; fail the run if
        the server is gone for good."""
        while True:
            yield self.env.timeout(min(250.0, self.reply_timeout_ms / 4))
            if self._failure:
                raise VlatimeError(self._failure)
            now = self.env.now
            for p in list(self._pending.values()):
                if now - p.sent_at > self.reply_timeout_ms:
                    self._resend(p, "no reply")

    def _request(self, obs: int, job: str, link: str = "main", **keys) -> _Pending:
        payload = dict(self.world.payload(obs))
        payload.update({protocol.JOB: job, protocol.OBS: obs, protocol.CAPTURE_NS: self.world.capture_ns(obs)})
        payload.update(keys)
        return _Pending(obs, link, payload)

    # -- replies ------------------------------------------------------------------------

    def _on_frame(self, frame: dict, t_ns: int) -> None:
        obs = frame.get(protocol.OBS)
        p = self._pending.get(obs)
        if p is None:
            return  # an answer to a request already answered (a resent one)
        if self._dropped(p):
            return
        # Now, on the control thread, the frame can be acted on: its transport ends here
        # (a frame that arrived during an env.step waited for the step to end).
        self.world.log_reply(obs, frame, t_ns, time.monotonic_ns())
        if p.stream is not None:
            self._on_stream_frame(p, frame)
            return
        del self._pending[obs]
        p.event.succeed(frame)

    def _dropped(self, p: _Pending) -> bool:
        after = self.drop_next_reply_after
        if after is None or p.extra.get("issued_after", -1) < after:
            return False
        self.drop_next_reply_after = None
        self.world.fault(f"drop-reply: the first reply to obs {p.obs} is dropped")
        p.sent_at = self.env.now  # the watchdog resends it after the reply timeout
        if p.stream is not None:
            p.extra["gap"] = True  # the frames after a lost one are discarded until it is resent
        return True

    def _on_stream_frame(self, p: _Pending, frame: dict) -> None:
        req = p.stream
        if frame.get("norm_exceeded"):
            del self._pending[p.obs]
            self.world.log_decision(req, frame.get(protocol.SALIENCY), False)
            req.decided.succeed(False)
            return
        index = int(frame.get("index", p.next_index))
        if index != p.next_index or p.extra.get("gap") and p.tries == 1:
            return  # a repeat after a resend, or a frame after a lost one
        p.next_index += 1
        p.sent_at = self.env.now  # a live stream is not timed out between frames
        values = np.asarray(frame["actions"], dtype=np.float32).reshape(-1)
        self.world.robot.push(Action(req.obs, self.env.now, req.capture, values=values))
        if index == 0:
            if req.judge is not None:
                self.world.log_decision(req, frame.get(protocol.SALIENCY), True)
            req.decided.succeed(True)
        if p.next_index == req.h:
            del self._pending[p.obs]

    # -- the three protocols ------------------------------------------------------------

    def chunk(self, obs: int, cycle: int, steps: int, step: str = "expert_step_chunk", prefix: Sequence = ()):
        """One chunk inference (a process step): returns the `Reply` with the actions.
        A frozen `prefix` goes with a plain chunk job as `PREV` and `FROZEN`."""
        if step == "guided_step":
            p = self._request(obs, "guided_chunk", **self._guidance())
        elif prefix:
            p = self._request(obs, "chunk", **self._prefix(prefix))
        else:
            p = self._request(obs, "chunk")
        p.payload[protocol.STEPS] = steps
        p.event = self.env.event()
        p.extra["issued_after"] = self.world.robot.started
        self._send(p)
        frame = yield p.event
        return Reply(obs, self.env.now, np.asarray(frame["actions"], dtype=np.float32))

    def _guidance(self) -> dict:
        """RTC's inputs: what is left of the current chunk, aligned to the new one."""
        chunk, dim = self.metadata.get("chunk", 10), self.metadata.get("action_dim", 7)
        prev = np.zeros((chunk, dim), np.float32)
        left = [a.values for a in self.world.robot.queue if a.values is not None][:chunk]
        if left:
            prev[: len(left)] = np.stack(left)[:, :dim]
        return {protocol.PREV: prev, protocol.FROZEN: 1, protocol.OVERLAP: max(1, len(left))}

    def _prefix(self, prefix: Sequence[Action]) -> dict:
        """A frozen prefix's inputs: its actions, aligned to the new chunk's first rows."""
        chunk, dim = self.metadata.get("chunk", 10), self.metadata.get("action_dim", 7)
        prev = np.zeros((chunk, dim), np.float32)
        rows = [a.values for a in prefix[:chunk] if a.values is not None]
        if rows:
            prev[: len(rows)] = np.stack(rows)[:, :dim]
        return {protocol.PREV: prev, protocol.FROZEN: len(rows)}

    def stream(self, req: StreamRequest) -> StreamRequest:
        """Send a streaming request; its actions reach the robot as frames arrive."""
        req.decided = self.env.event()
        keys = {protocol.H: req.h}
        if req.judge is not None:
            pending = self.world.pending_sum()
            keys[protocol.GATE] = {"pending_sum": pending, "eta": float(req.eta)}
        p = self._request(req.obs, "stream", **keys)
        p.stream = req
        p.extra["issued_after"] = self.world.robot.started
        self._send(p)
        return req

    def post(self, box, m: Mailed, cycle: int):
        """lerobot's blocking SendObservations (a process step)."""
        p = self._request(
            m.obs,
            "post",
            link="post",
            **{protocol.SESSION: self.world.session, protocol.TIMESTEP: m.timestep, protocol.MUST_GO: m.must_go},
        )
        p.event = self.env.event()
        self.world.remember(m)
        self._send(p)
        yield p.event

    def get_actions(self, box, steps: int, inference_latency: float):
        """lerobot's GetActions (a process step): returns (the observation taken, the `Reply`)."""
        self._asks = getattr(self, "_asks", 0) - 1  # asks have ids of their own, below every observation's
        ask = self._asks
        payload = {
            protocol.JOB: "get_actions",
            protocol.OBS: ask,
            protocol.SESSION: self.world.session,
            protocol.STEPS: steps,
            protocol.INFERENCE_LATENCY_MS: inference_latency,
        }
        p = _Pending(ask, "get", payload, event=self.env.event())
        self._send(p)
        frame = yield p.event
        m = self.world.recall(int(frame[protocol.TAKEN]))
        return m, Reply(m.obs, self.env.now, np.asarray(frame["actions"], dtype=np.float32))
