"""A real run's log as it happens: durable JSON Lines (`runtime.logs`), written by
the robot loop and the server proxy, and kept in memory.

The robot writes its executions here exactly as it does in simulation
(`add`); the server proxy adds what the wire tells: each request sent, each
reply with the server's spans (observe, vision, predictor, the generation
steps), and the transport both ways, read off the two processes' timestamps
on the one host clock. `run()` turns the records into the shared run format
(`vlatime.runtime.convert`), the same conversion a log file gets after a
crash, so a live run and its file measure the same.
"""

from __future__ import annotations

import os
import time
from typing import Optional

import numpy as np

from vlatime.runtime.logs import LogFile
from vlatime.timeline.events import EXECUTE
from vlatime.transport import protocol

#: The client log's format: 2 stamps a request's send span when the request is written (the
#: robot's `send` stage), 1 (or none) stamped it once, before. A run logged in another format is
#: made again, not reused (`vlatime.validate.inputs.run_key`).
LOG_FORMAT = 2


class LiveLog:
    """The records of one real run (see the module docstring)."""

    def __init__(self, env, path, header: dict) -> None:
        self.env = env
        self.records: list[dict] = []
        self.file = LogFile(path)
        self.file.header("client", log_format=LOG_FORMAT, **header)
        self.robot = None  # set by the world: executions carry their capture times
        self._sent_ns: dict[int, int] = {}

    def write(self, record: dict) -> None:
        self.records.append(record)
        self.file.write(record)

    def run(self):
        """The run so far in the shared format (`convert.LiveRun`)."""
        from vlatime.runtime.convert import to_run

        return to_run(self.records)

    # -- the robot's interface (EventLog.add) ---------------------------------------------

    def add(self, stage: int, start: float, end: float, cycle: int, action: int = -1, obs: int = -1) -> None:
        if stage != EXECUTE:  # the live robot logs only its executions here
            return
        cap, fresh = self.robot.capture[action], self.robot.fresh[action]
        self.write(
            {
                "kind": "span",
                "proc": "client",
                "stage": "execute",
                "t0_ns": self._ns(start),
                "t1_ns": self._ns(end),
                "obs": obs,
                "cycle": cycle,
                "action": action,
                "capture_ns": self._ns(cap),
                "fresh_ns": self._ns(fresh),
            }
        )

    def _ns(self, ms: float) -> int:
        return self.env.t0_ns + int(round(ms * 1e6))

    # -- what the client does ------------------------------------------------------------

    def span(self, proc: str, stage: str, t0_ns: int, t1_ns: int, **extra) -> None:
        self.write({"kind": "span", "proc": proc, "stage": stage, "t0_ns": t0_ns, "t1_ns": t1_ns, **extra})

    def step(self, action: int, ms: float, command=None) -> None:
        """How long action `action`'s env.step took (the replay's execute stage), and
        the command it stepped: env.step's time depends on it (benchmarks/execute_ab.py)."""
        record = {"kind": "step", "action": action, "ms": ms}
        if command is not None:
            record["command"] = [round(float(x), 5) for x in command]
        self.write(record)

    def sent(self, obs: int, payload: dict, done_ns: Optional[int] = None) -> None:
        """A request sent: from its stamp to `done_ns`, when the control thread had written it
        (the robot's `send` stage, with the capture before it)."""
        t = payload.get(protocol.SENT_NS, time.monotonic_ns())
        self._sent_ns[obs] = t
        t1 = t if done_ns is None else max(t, done_ns)
        self.span("client", "send", t, t1, obs=obs, job=payload.get(protocol.JOB), gated=protocol.GATE in payload)

    def reply(self, obs: int, frame: dict, t_ns: int, delivered_ns: int | None = None) -> None:
        """A reply frame that arrived at `t_ns` and reached the control thread
        at `delivered_ns`: its server spans, and the transport both ways (the
        reply's up to its delivery: until then the client cannot act on it)."""
        declined = bool(frame.get("norm_exceeded"))
        t1_ns = t_ns if delivered_ns is None else max(t_ns, delivered_ns)
        self.span("client", "recv", t_ns, t1_ns, obs=obs, index=frame.get("index"), declined=declined)
        for stage, t0, t1 in frame.get(protocol.SPANS) or []:
            self.span("server", stage, int(t0), int(t1), obs=obs, declined=declined)
        recv, out = frame.get(protocol.RECV_NS), frame.get(protocol.SENT_NS)
        sent = self._sent_ns.pop(obs, None)
        if sent is not None and recv is not None and int(recv) > sent:
            self.span("net", "transport", sent, int(recv), obs=obs)
        if out is not None and t1_ns > int(out):
            self.span("net", "transport", int(out), t1_ns, obs=obs)

    def decision(self, req, saliency: Optional[float], went: bool, pending: np.ndarray) -> None:
        self.write(
            {
                "kind": "decide",
                "obs": req.obs,
                "first": req.first,
                "action_norm": float(np.linalg.norm(pending)),
                "embedding_change": saliency,
                "eta": req.eta,
                "went": went,
            }
        )

    def close(self, **end) -> None:
        self.write({"kind": "end", "t_ns": time.monotonic_ns(), "loadavg": list(os.getloadavg()), **end})
        self.file.close()
