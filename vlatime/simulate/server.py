"""The policy server as the simulator runs it: three protocols, one accelerator.

Each pipeline talks to its server in the protocol of the code it models:

- **request and reply** (openpi's websocket server; sync, rtc, vlash,
  temporal ensembling): the observation travels to the server, observe and
  the chunk's denoising steps run on the accelerator, the chunk travels back;
- **streaming** (StreamingVLA's server; the afm variants): the server handles
  one message at a time, in order. Each is an observation after which the
  expert streams one action per forward; an early observation gated by the
  saliency predictor first runs the vision share of observe and the
  predictor, and is answered `norm_exceeded` when the gate declines;
- **mailbox** (lerobot's async policy server; smolvla): the client posts
  observations into a queue of one, which drops the superseded ones; the
  client's receiver asks for actions again as soon as it has some, and the
  server answers no sooner than `inference_latency` after the question
  arrived.

Transport is a one-way delay per message (and per streamed action), of the
message's kind (`vlatime.simulate.payloads.KINDS`): over a network link its
payload crosses the link's bandwidth too. On a lossy link a chunk request is
sent again after a lost request or reply and run again, as the live client
does; the other messages are resent on their own (`Engine.delivery`). The
runtime (`vlatime.validate`) speaks the same protocols to a real server.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Generator, Optional, Sequence

import simpy

from vlatime.simulate.robot import Action
from vlatime.timeline.events import GENERATE, OBSERVE, PREDICTOR, TRANSPORT


@dataclass
class Reply:
    """What came back for observation `obs`, at time `at`: a chunk's actions
    (the vectors, where a real model made them) or a decision."""

    obs: int
    at: float
    actions: Any = None


@dataclass
class StreamRequest:
    """One message to a streaming server: an observation, and, for an early
    observation gated on the server, the gate (`judge()` says whether it goes
    ahead, after the predictor has run)."""

    obs: int
    cycle: int
    capture: float
    h: int
    first: int
    judge: Optional[Callable[[], bool]] = None
    on_path: bool = True
    """Whether the gate's predictor holds the accelerator (the released code) or
    runs beside it and delays nothing."""
    eta: Optional[float] = None
    """The gate's threshold on the predicted embedding change, for a real server."""
    decided: Optional[simpy.Event] = None
    """Fires with True when the first streamed action reaches the client, or
    False when `norm_exceeded` does."""


@dataclass(slots=True)
class Mailed:
    """An observation posted to a lerobot-style mailbox."""

    obs: int
    capture: float
    timestep: int
    must_go: bool


@dataclass
class Mailbox:
    """lerobot's policy-server queue of one, with its filter.

    An observation is accepted if it is `must_go`, if nothing was processed
    yet, or if its timestep was never taken for inference; an accepted one
    replaces a waiting one. (lerobot also drops a near-duplicate joint state,
    L2 < 1 in raw units; a simulated robot has no joint state, so only the
    timestep filter applies here: it catches the idle robot's repeats.)
    """

    waiting: Optional[Mailed] = None
    predicted: set = field(default_factory=set)
    processed: bool = False
    dropped: int = 0

    def offer(self, m: Mailed) -> bool:
        if not (m.must_go or not self.processed or m.timestep not in self.predicted):
            self.dropped += 1
            return False
        if self.waiting is not None:
            self.dropped += 1
        self.waiting = m
        return True

    def take(self) -> Mailed:
        m, self.waiting = self.waiting, None
        self.predicted.add(m.timestep)
        self.processed = True
        return m


class SimServer:
    """The three protocols on the engine's accelerator and transport."""

    def __init__(self, engine) -> None:
        self.engine = engine
        self.env = engine.env
        self._requests: Optional[simpy.Store] = None
        self._posted: Optional[simpy.Event] = None

    # -- request and reply --------------------------------------------------------------

    def chunk(self, obs: int, cycle: int, steps: int, step: str = "expert_step_chunk", prefix: Sequence = ()):
        """One chunk inference as the client sees it (a process step): returns the
        `Reply`. A frozen `prefix` changes what the model generates, not how long
        its steps take, so the timeline ignores it."""
        eng = self.engine
        if eng.lossy:
            return (yield from self._chunk_resent(obs, cycle, steps, step))
        arrived = eng.send(cycle, obs, "observation")
        if arrived is not None:
            yield arrived
        yield from eng.observe(obs, cycle)
        yield from eng.generate_chunk(obs, cycle, step=step, steps=steps)
        arrived = eng.send(cycle, obs, "chunk")
        if arrived is not None:
            yield arrived
        return Reply(obs, self.env.now)

    def _chunk_resent(self, obs: int, cycle: int, steps: int, step: str):
        """`chunk` over a lossy link, as the live client runs it: after a lost request,
        or a lost reply, the request goes again at the watchdog's resend
        (`Link.resend_at` of when it was last sent), and the server runs it again.
        (The model assumes a reply timeout longer than an inference: a reply that
        is only late is not asked for twice.)"""
        eng, link = self.engine, self.engine.network.link
        sent = self.env.now
        while True:
            d = eng.attempt("observation")
            if eng.lost():
                yield from self._carry(max(0.0, link.resend_at(sent) - self.env.now), cycle, obs)
                sent = self.env.now
                continue
            yield from self._carry(d, cycle, obs)
            yield from eng.observe(obs, cycle)
            yield from eng.generate_chunk(obs, cycle, step=step, steps=steps)
            d = eng.attempt("chunk")
            if eng.lost():
                yield from self._carry(max(0.0, link.resend_at(sent) - self.env.now), cycle, obs)
                sent = self.env.now
                continue
            yield from self._carry(d, cycle, obs)
            return Reply(obs, self.env.now)

    def _carry(self, d: float, cycle: int, obs: int):
        """A message (or the wait for its resend) that takes `d` ms, logged as transport."""
        if d > 0:
            t = self.env.now
            self.engine.log.add(TRANSPORT, t, t + d, cycle, -1, obs)
            yield self.env.timeout(d)

    # -- streaming ----------------------------------------------------------------------

    def stream(self, req: StreamRequest) -> StreamRequest:
        """Send `req` (not a process step: the client goes on); its actions reach
        the robot as they stream, and `req.decided` fires on the first reply."""
        if self._requests is None:
            self._requests = simpy.Store(self.env)
            self.env.process(self._stream_server())
        # Only a gated request has a verdict to wait for (the others' first frame is just an action).
        req.decided = self.env.event() if req.judge is not None else None
        d = self.engine.delivery("observation")
        if d > 0:
            self.env.process(self._deliver(req, d))
        else:
            self._requests.put(req)  # no transport: no process needed to carry it
        return req

    def _deliver(self, req: StreamRequest, d: float):
        t = self.env.now
        self.engine.log.add(TRANSPORT, t, t + d, req.cycle, -1, req.obs)
        yield self.env.timeout(d)
        self._requests.put(req)

    def _stream_server(self):
        eng = self.engine
        while True:
            req = yield self._requests.get()
            if req.judge is not None:
                goes = yield from self._gate(req)
                if not goes:
                    self.env.process(self._decline(req))
                    continue
            else:
                yield from eng.observe(req.obs, req.cycle)
            yield from self._generate_stream(req)

    def _gate(self, req: StreamRequest):
        """The early observation's vision share and the predictor; then, if the
        gate lets it through, the rest of observe. Returns whether it did.

        The vision pass of an observation that goes ahead is part of its
        observe; that of a declined one was spent on the gate alone, and is
        logged with the predictor."""
        eng = self.engine
        # Draw only what runs, in the order it runs: a replay of a real run feeds
        # each stage its measured durations in order.
        vision = eng.draw["observe_vision"]() if req.on_path and "observe_vision" in eng.draw else 0.0
        pred = eng.draw["predictor"]()
        goes = req.judge()
        if req.on_path:
            # The predictor reads the first image's vision embedding, which the
            # observation computes anyway: the vision share runs once, before it.
            if vision > 0:
                yield from eng.accelerator.run(
                    OBSERVE if goes else PREDICTOR, (vision,), req.cycle, req.obs, kind="observe_vision"
                )
            yield from eng.accelerator.run(PREDICTOR, (pred,), req.cycle, req.obs, kind="predictor")
        else:
            t = self.env.now
            eng.log.add(PREDICTOR, t, t + pred, req.cycle, -1, req.obs)
            vision = 0.0
        if goes:
            full = eng.draw["observe"]()
            # what is left of observe once its vision share ran: a kind of its own to a batching scheduler
            rest = "observe_rest" if vision > 0 else "observe"
            yield from eng.accelerator.run(OBSERVE, (max(0.0, full - vision),), req.cycle, req.obs, kind=rest)
        return goes

    def _decline(self, req: StreamRequest):
        arrived = self.engine.send(req.cycle, req.obs, "notice")
        if arrived is not None:
            yield arrived
        req.decided.succeed(False)

    def _generate_stream(self, req: StreamRequest):
        eng, robot = self.engine, self.engine.robot
        step, transport, pay = eng.draw["expert_step"], eng.draw[eng.leg["action"]], eng.pay["action"]
        add, detailed = eng.log.add, eng.detailed
        first, obs, capture = req.first, req.obs, req.capture
        handed = 0
        lossy = eng.lossy  # a lost frame is resent on its own: see `Engine.delivery`

        def hand_over(ends):
            # All the ends at once on a lane; one at a time under a fleet's batching scheduler.
            nonlocal handed
            acts = []
            for i, end in enumerate(ends, first + handed):
                t = eng.delivery("action", at=end) if lossy else transport() + pay
                if t > 0 and detailed:
                    add(TRANSPORT, end, end + t, obs, i, obs)
                acts.append(Action(obs, end + t, capture))
            robot.extend(acts)
            if req.decided is not None and not handed:
                self.env.process(self._first_frame(req, acts[0].ready))
            handed += len(ends)

        yield from eng.accelerator.run(
            GENERATE,
            [step() for _ in range(req.h)],
            obs,
            obs,
            range(first, first + req.h),
            on_start=hand_over,
            kind="expert_step",
        )

    def _first_frame(self, req: StreamRequest, at: float):
        if at > self.env.now:
            yield self.env.timeout(at - self.env.now)
        req.decided.succeed(True)

    # -- mailbox ------------------------------------------------------------------------

    def post(self, box: Mailbox, m: Mailed, cycle: int) -> Optional[Generator]:
        """lerobot's blocking SendObservations: the observation reaches the
        server's queue of one, and the client waits for the ack. Returns the
        wait (a process step to run), or None when both legs took no time: the
        client posts on every tick, so a free post must cost no generator."""
        there = self.engine.send(cycle, m.obs, "observation")
        if there is not None:
            return self._post_after(there, box, m, cycle)
        back = self._arrive(box, m, cycle)
        return None if back is None else self._wait(back)

    def _post_after(self, there: simpy.Event, box: Mailbox, m: Mailed, cycle: int):
        yield there
        back = self._arrive(box, m, cycle)
        if back is not None:
            yield back

    @staticmethod
    def _wait(event: simpy.Event):
        yield event

    def _arrive(self, box: Mailbox, m: Mailed, cycle: int) -> Optional[simpy.Event]:
        """The observation reaches the mailbox; returns the ack's leg back (None: no time)."""
        if box.offer(m) and self._posted is not None and not self._posted.triggered:
            self._posted.succeed()
        return self.engine.send(cycle, m.obs, "notice")

    def get_actions(self, box: Mailbox, steps: int, inference_latency: float):
        """lerobot's GetActions (a process step): waits at the server for an
        observation, runs it, answers no sooner than `inference_latency` after
        the question arrived. Returns (the `Mailed` observation, the `Reply`).

        An answer that reaches the client while the robot executes an action is
        taken when that execution ends, after the control loop's step (the
        action's timestep is then the latest, and the next observation sent):
        the live client's one thread runs an env.step to its end before it
        handles a frame (`vlatime.runtime.client.clock`), so its receiver acts
        and asks again only then. Taken sooner, the answer would queue the
        timestep in progress again."""
        eng = self.engine
        arrived = eng.send(-1, kind="ask")
        if arrived is not None:
            yield arrived
        asked = self.env.now
        while box.waiting is None:
            self._posted = self.env.event()
            yield self._posted
        m = box.take()
        yield from eng.observe(m.obs, m.obs)
        yield from eng.generate_chunk(m.obs, m.obs, steps=steps)
        pad = asked + inference_latency - self.env.now
        if pad > 0:
            yield self.env.timeout(pad)
        arrived = eng.send(m.obs, m.obs, "chunk")
        if arrived is not None:
            yield arrived
        stepped = eng.robot.when_stepped()
        if stepped is not None:
            yield stepped
        return m, Reply(m.obs, self.env.now)
