"""A real run's records in the shared run format, and the stage durations it measured.

`to_run(records)` gives what a simulated run gives (an `EventLog` with the
simulator's stage codes, the capture times of each executed action's
observation and of its newest source), so `metrics.compute` measures it, and
`vlatime.report` draws it, with the code that serves simulated runs. It works
on a live run's records and on a log file read back after a crash alike.

`replay_profile(run, profile)` is the profile a replay simulates: the run's
own stage durations, in the order they happened (`sequence` distributions),
so the simulator's timing is the real run's and only its rules are its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Optional

import numpy as np

from vlatime.profile.distributions import Replay
from vlatime.profile.schema import Profile
from vlatime.runtime.sends import send_costs, sends_in_actions
from vlatime.timeline.events import EXECUTE, GENERATE, OBSERVE, PREDICTOR, TRANSPORT, EventLog
from vlatime.timeline.metrics import Metrics, accelerator_busy, compute

_SERVER = {"observe": OBSERVE, "generate": GENERATE, "predictor": PREDICTOR}


@dataclass
class LiveRun:
    """A real run in the shared format, plus what it measured stage by stage."""

    events: EventLog
    capture: np.ndarray
    fresh: np.ndarray
    header: dict
    start: dict
    end: Optional[dict]
    faults: list[dict] = field(default_factory=list)
    decisions: list[dict] = field(default_factory=list)
    durations: dict[str, list[float]] = field(default_factory=dict)
    jobs: dict[int, str] = field(default_factory=dict)
    idle_before: list[float] = field(default_factory=list)
    """How long the robot idled before each action of `durations["execute"]`, in its order (ms):
    from the previous action's span end to its own span start; inf for the first, nan for one
    with no span. `vlatime.validate.served` tells cold steps from warm ones by it."""
    sends_in_actions: int = 0
    """How many of `durations["send"]` the robot made inside an action's span (between its
    start and its step): those actions' execute times hold them."""

    @property
    def actions(self) -> int:
        return int(self.capture.size)

    def metrics(self) -> Metrics:
        a = self.events.arrays()
        wall = float(a["end"][a["stage"] == EXECUTE].max())
        return compute(self.events, self.capture, accelerator_busy(self.events, wall), self.fresh)


def _sorted_spans(spans: list) -> list:
    return sorted(spans, key=lambda s: (s[1], s[2]))


def to_run(records: Iterable[dict]) -> LiveRun:
    """Records (a `LiveLog`'s, or `logs.read(path)`) as a `LiveRun`."""
    header, start, end = {}, {}, None
    execs, other, faults, decisions, steps = [], [], [], [], {}
    jobs: dict[int, str] = {}
    gated: set[int] = set()
    for r in records:
        kind = r.get("kind")
        if kind == "header":
            header = r
        elif kind == "start":
            start = r
        elif kind == "end":
            end = r
        elif kind == "fault":
            faults.append(r)
        elif kind == "decide":
            decisions.append(r)
        elif kind == "step":
            steps[int(r["action"])] = float(r["ms"])
        elif kind == "span" and r["stage"] == "execute":
            execs.append(r)
        elif kind == "span":
            if r["stage"] == "send" and r.get("job"):
                jobs[int(r["obs"])] = r["job"]
                if r.get("gated"):
                    gated.add(int(r["obs"]))
            other.append(r)
    t0 = int(start.get("t0_ns", header.get("t0_ns", 0)))
    ms = lambda ns: (int(ns) - t0) / 1e6  # noqa: E731
    events = EventLog()
    execs.sort(key=lambda r: r["action"])
    for r in execs:
        events.add(EXECUTE, ms(r["t0_ns"]), ms(r["t1_ns"]), int(r["cycle"]), int(r["action"]), int(r["obs"]))
    spans, vision = [], []
    for r in other:
        stage, obs = r["stage"], int(r.get("obs", -1))
        if r["proc"] == "net" and stage == "transport":
            spans.append((TRANSPORT, ms(r["t0_ns"]), ms(r["t1_ns"]), obs))
        elif r["proc"] == "server" and stage == "vision":
            code = PREDICTOR if r.get("declined") else OBSERVE
            spans.append((code, ms(r["t0_ns"]), ms(r["t1_ns"]), obs))
            vision.append((obs, ms(r["t0_ns"]), ms(r["t1_ns"]), bool(r.get("declined"))))
        elif r["proc"] == "server" and stage in _SERVER:
            spans.append((_SERVER[stage], ms(r["t0_ns"]), ms(r["t1_ns"]), obs))
    for code, s, e, obs in sorted(spans, key=lambda x: (x[0], x[1], x[2])):
        events.add(code, s, e, obs, -1, obs)
    capture = np.array([ms(r["capture_ns"]) for r in execs], dtype=float)
    fresh = np.array([ms(r["fresh_ns"]) for r in execs], dtype=float)
    run = LiveRun(events, capture, fresh, header, start, end, faults, decisions, jobs=jobs)
    if (header.get("execution") or {}).get("mode") == "measured":
        # Back to back, an action costs the robot its span: env.step and the control loop's own
        # work around it (the command, the log, the next event), which the simulator's robot lacks.
        steps = {int(r["action"]): ms(r["t1_ns"]) - ms(r["t0_ns"]) for r in execs}
    mode = (header.get("execution") or {}).get("mode")
    run.durations = _durations(other, vision, steps, jobs, gated, ms, execs, mode)
    run.idle_before = _idle_before(execs, sorted(steps), ms)
    run.sends_in_actions = sends_in_actions(other, execs) if "send" in run.durations else 0
    return run


def _idle_before(execs: list, actions: list[int], ms) -> list[float]:
    """`LiveRun.idle_before` of `actions` (`execs` sorted by action)."""
    gap: dict[int, float] = {}
    prev_end = None
    for r in execs:
        start = ms(r["t0_ns"])
        gap[int(r["action"])] = float("inf") if prev_end is None else start - prev_end
        prev_end = ms(r["t1_ns"])
    return [gap.get(a, float("nan")) for a in actions]


#: The jobs whose work runs on the accelerator lane: their messages' legs reach the lane.
LANE_JOBS = ("chunk", "guided_chunk", "stream")


def _durations(other, vision, steps, jobs, gated, ms, execs=(), mode=None) -> dict[str, list[float]]:
    """Each stage's measured durations in the order they ran (see the module docstring).

    The stages tile a request's time end to end, so nothing the client and the
    server spend on it falls between two of them (`benchmarks/halt_anatomy.py`
    shows each piece):

    - a request's `transport` runs from its capture to its job being queued on
      the lane: the client's capture and send, the network, the server's
      decoding and the building of the model's inputs (`request_leg`);
    - `observe` is the vision span's start to the prefix pass's end;
    - a generation's first step runs from the end of its own observe (the
      hand-off to the generation, on and off the lane), each later one from
      the end of the step before (`_cadence`);
    - a reply's leg (`reply_transport`) runs from the end of the model work in it to the
      client having decoded the frame (`reply_leg`); what it waits after that
      for the control thread (an env.step in progress) the simulator's robot
      queue, or its mailbox client (`SimServer.get_actions`), waits by itself.

    The profile measured through the serving stack (`vlatime.validate.served`)
    reads its stages with this same function, so profile, simulator and replay
    mean one thing by each stage name."""
    out: dict[str, list[float]] = {
        k: []
        for k in (
            "observe",
            "observe_vision",
            "predictor",
            "expert_step",
            "expert_step_chunk",
            "guided_step",
            "transport",
            "reply_transport",
        )
    }
    passed_vision = {obs: (s, e) for obs, s, e, declined in vision if not declined}
    by_start = sorted((r for r in other if r["proc"] in ("server", "net")), key=lambda r: r["t0_ns"])
    cadence = _cadence(by_start, ms)
    legs = _Legs(other, by_start, jobs, execs, mode, steps)
    for r in by_start:
        stage, obs = r["stage"], int(r.get("obs", -1))
        d = ms(r["t1_ns"]) - ms(r["t0_ns"])
        if stage == "observe":
            # The simulator draws a gated observation's full observe, then runs what the vision pass left.
            v = passed_vision.get(obs)
            if v is None:
                out["observe"].append(d)
            elif obs in gated:
                out["observe"].append(d + v[1] - v[0])
            else:
                out["observe"].append(ms(r["t1_ns"]) - v[0])
        elif stage == "vision" and obs in gated:
            out["observe_vision"].append(d)
        elif stage == "predictor":
            out["predictor"].append(d)
        elif stage == "generate":
            job = jobs.get(obs, "chunk")
            key = "expert_step" if job == "stream" else "guided_step" if job == "guided_chunk" else "expert_step_chunk"
            out[key].append(cadence.get(id(r), d))
        elif stage == "transport" and r["proc"] == "net":
            up, leg = legs.duration(r, ms)
            out["transport" if up else "reply_transport"].append(leg)
    out["execute"] = [steps[i] for i in sorted(steps)]
    out["send"] = send_costs(other, ms)
    return {k: v for k, v in out.items() if v}


class _Legs:
    """Where each message's leg starts and ends (see `_durations`)."""

    _MODEL = ("vision", "observe", "predictor", "generate")

    def __init__(self, other: list, by_start: list, jobs: dict[int, str], execs=(), mode=None, steps=None) -> None:
        self.jobs = jobs
        # When each env.step ran (its `step` ms from its action's start; a measured one is its span): the
        # client's one thread takes no frame then.
        steps = steps or {}
        self._stepping = sorted(
            (
                int(r["t0_ns"]),
                int(r["t1_ns"]) if mode == "measured" else int(r["t0_ns"] + steps.get(r["action"], 0) * 1e6),
            )
            for r in execs
        )
        # The robot's actions, to tell whether it stood idle: its own wake-up after an action,
        # and before the next, are then the message's (the simulator's robot wakes at once).
        # On `period` the robot waits for its grid, which the simulator models, so not there.
        self.execs = (
            sorted((int(r["t0_ns"]), int(r["t1_ns"]), int(r["obs"])) for r in execs) if mode != "period" else []
        )
        self._starts = [e[0] for e in self.execs]
        #: When the control thread last took a frame: a capture it decided on then waited no action.
        self._delivered = sorted(int(r["t1_ns"]) for r in other if r["proc"] == "client" and r["stage"] == "recv")
        self.capture: dict[int, int] = {}
        self.decoded: dict[tuple[int, int], int] = {}  # (obs, delivered) -> decoded, of each reply frame
        for r in other:
            if r["proc"] == "client" and r["stage"] == "capture":
                self.capture.setdefault(int(r.get("obs", -1)), int(r["t0_ns"]))
            elif r["proc"] == "client" and r["stage"] == "recv":
                self.decoded[(int(r.get("obs", -1)), int(r["t1_ns"]))] = int(r["t0_ns"])
        self.server: dict[int, list] = {}
        self.model_ends: list[tuple[int, int]] = []  # (t1_ns, obs) of every model span, in order
        for r in by_start:
            if r["proc"] == "server":
                self.server.setdefault(int(r.get("obs", -1)), []).append(r)
                if r["stage"] in self._MODEL:
                    self.model_ends.append((int(r["t1_ns"]), int(r.get("obs", -1))))
        self.model_ends.sort()
        self._first_leg: set[int] = set()

    def duration(self, r: dict, ms) -> tuple[bool, float]:
        """Whether a `net` transport span is a request's leg (else a reply's), and the leg in ms."""
        obs, t0, t1 = int(r.get("obs", -1)), int(r["t0_ns"]), int(r["t1_ns"])
        spans = self.server.get(obs, [])
        recv = next((s for s in spans if s["stage"] == "recv" and int(s["t0_ns"]) == t1), None)
        if recv is not None:
            return True, self.request_leg(obs, t0, recv, spans, ms)
        return False, self.reply_leg(obs, t0, t1, spans, ms)

    def request_leg(self, obs: int, sent: int, recv: dict, spans: list, ms) -> float:
        """From the capture (the first time this observation is sent) to its first model
        piece starting, less the time that piece queued behind another request's work
        (the simulator's accelerator queues it itself)."""
        start = sent
        if obs not in self._first_leg and self.capture.get(obs, sent + 1) <= sent:
            start = self.capture[obs]
            if self.jobs.get(obs) in LANE_JOBS:
                start = self._idle_since(start)
        self._first_leg.add(obs)
        end = int(recv["t1_ns"])
        if self.jobs.get(obs) in LANE_JOBS:
            queued = next((s for s in spans if s["stage"] == "lane_wait" and int(s["t0_ns"]) >= end), None)
            began = next((s for s in spans if s["stage"] in self._MODEL and int(s["t0_ns"]) >= end), None)
            if queued is not None and began is not None:
                q, b = int(queued["t0_ns"]), int(began["t0_ns"])
                busy = max((t for t, o in self.model_ends if o != obs and t <= b), default=q)
                end = b - max(0, min(busy, b) - q)
        return ms(end) - ms(start)

    def reply_leg(self, obs: int, sent: int, t1: int, spans: list, ms) -> float:
        """From the end of the model work the frame carries to the client having decoded it:
        a frame that arrives during an env.step then waits for the step's end, as the
        simulator's robot queue (and its mailbox client) has it wait, so that wait is no part
        of the leg. (A mailbox's frame ends at its delivery otherwise: the robot's loop takes it.)"""
        start, end = sent, t1
        decoded = self.decoded.get((obs, t1), t1)
        if self.jobs.get(obs) in LANE_JOBS:
            ends = [int(s["t1_ns"]) for s in spans if s["stage"] in self._MODEL and int(s["t1_ns"]) <= sent]
            if ends:
                start = max(ends)
            end = self._idle_until(decoded, obs)
        elif self._in_step(decoded):
            end = decoded  # a mailbox's answer waits for the step by itself (`SimServer.get_actions`)
        return ms(end) - ms(start)

    def _in_step(self, t: int) -> bool:
        """Whether an env.step was running at `t`."""
        import bisect

        i = bisect.bisect_right(self._stepping, (t, float("inf"))) - 1
        return i >= 0 and self._stepping[i][1] > t

    def _idle_since(self, t: int) -> int:
        """When the robot, idle at `t`, last had something to act on: its last action's end,
        or a frame taken after it (`t` if an action was running)."""
        import bisect

        i = bisect.bisect_right(self._starts, t) - 1
        if i < 0 or self.execs[i][1] > t:
            return t
        j = bisect.bisect_right(self._delivered, t) - 1
        return max(self.execs[i][1], self._delivered[j] if j >= 0 else 0)

    def _idle_until(self, t: int, obs: int) -> int:
        """When the robot, idle at `t`, started its next action, if that action is `obs`'s
        (`t` if it was busy, or went on with another observation's)."""
        import bisect

        i = bisect.bisect_right(self._starts, t)
        if i > 0 and self.execs[i - 1][1] > t:
            return t  # an action was running when the frame came
        if i < len(self.execs) and self.execs[i][2] == obs:
            return self.execs[i][0]
        return t


def _cadence(spans: list[dict], ms) -> dict[int, float]:
    """The server's cost per step of a generation: from one step's end to the next's.

    Between two steps of one observation's generation the server runs its
    own loop, logs the span and, streaming, packs and sends the action's
    frame: that is part of what each step costs it (the simulator's
    `expert_step` or `expert_step_chunk`), so step k > 0 lasts from the end of
    step k - 1 to its own end, and the first step from the end of its own
    observe (the hand-off from the prefix pass to the generation). A gap that
    another lane piece ran in (a queued early observation) is not a step's:
    after another piece a step counts alone."""
    out: dict[int, float] = {}
    prev = None  # the lane's previous piece: (obs, stage, end)
    for r in spans:
        if r["proc"] != "server" or r["stage"] not in ("vision", "observe", "predictor", "generate"):
            continue
        obs, end = int(r.get("obs", -1)), ms(r["t1_ns"])
        if r["stage"] == "generate" and prev is not None and prev[0] == obs and prev[1] in ("generate", "observe"):
            out[id(r)] = end - prev[2]
        prev = (obs, r["stage"], end)
    return out


def saliency_trace(run: LiveRun, n_eo: int) -> tuple[list[float], list[float]]:
    """The run's early-observation decisions as a saliency trace: per step, the
    pending actions' norm and the predicted embedding change where measured
    (nan elsewhere), so a simulation decides as the run did."""
    n = run.actions + 64
    an, ec = [float("nan")] * n, [float("nan")] * n
    for d in run.decisions:
        step = d.get("step", d.get("first", 0) - n_eo)
        if 0 <= step < n:
            if d.get("action_norm") is not None:
                an[step] = float(d["action_norm"])
            if d.get("embedding_change") is not None:
                ec[step] = float(d["embedding_change"])
            elif d.get("went") and d.get("eta") is not None:
                ec[step] = float(d["eta"])  # a server that did not say how much, only that it passed
    return an, ec


def replay_profile(run: LiveRun, profile: Profile) -> Profile:
    """`profile` with every stage the run measured replaced by its durations in order."""
    st = profile.stages
    upd = {name: Replay(samples_ms=[max(0.0, x) for x in xs]) for name, xs in run.durations.items()}
    if "expert_step" not in upd and "expert_step_chunk" in upd:
        upd["expert_step"] = st.expert_step
    if "execute" in upd:
        # The run's steps, cold and warm, in their own order, each span with the sends made in it.
        upd["execute_cold"] = upd["send"] = None
    stages = st.model_copy(update=upd)
    return profile.model_copy(
        update={"stages": stages, "name": f"{profile.name} (replay)", "raw_samples": {}, "warmup_samples": {}}
    )
