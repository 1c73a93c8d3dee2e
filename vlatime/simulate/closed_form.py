"""The StreamingVLA equations, and their exact steady state where they saturate.

The paper (Sec. 3, Appendix C.1) gives, per observation cycle of horizon h:

    T_action = ((T_o + T_g + T_e) - (O_ge + O_oe)) / h
    T_halt   = (T_o + T_g) - (O_ge + O_oe)
    O_ge     = (h - 1) * min(T_g / h, T_e / h)       (AFM; 0 for chunking)
    O_oe     = N_eo * T_e / h                        (early observation)

`paper()` is that equation verbatim. The overlaps it assumes cannot always
happen: early observation cannot overlap more execution than the observe stage
lasts, on a shared accelerator it cannot start before the cycle's generation has
finished, and the robot cannot halt for a negative time. `afm()` therefore
derives the periodic schedule of AFM with early observation exactly (constant
latencies, one accelerator) and measures the overlaps on it. Where the paper's
assumptions hold the two agree; where they don't, `afm()` is what a real
timeline gives, and `regime` says which case applies.

All latencies are in ms; each function takes the per-stage means.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional


@dataclass(frozen=True)
class ClosedForm:
    """Steady-state metrics of one pipeline from the equations."""

    T_action_ms: float
    T_halt_ms: float
    O_ge_ms: float
    O_oe_ms: float
    period_ms: float
    h: float
    regime: str = ""
    paper_O_ge_ms: float | None = None
    paper_O_oe_ms: float | None = None
    extra: dict = field(default_factory=dict)


def paper(T_o: float, T_g: float, T_e: float, h: float, O_ge: float = 0.0, O_oe: float = 0.0) -> ClosedForm:
    """Equation 1 of the paper with the overlaps given as inputs."""
    P = T_o + T_g + T_e - O_ge - O_oe
    return ClosedForm(P / h, T_o + T_g - O_ge - O_oe, O_ge, O_oe, P, h, "paper equation", O_ge, O_oe)


def sync(
    observe: float,
    step: float,
    denoise_steps: int,
    execute: float,
    h: int,
    transport: float = 0.0,
    mode: str = "measured",
    period: float | None = None,
) -> ClosedForm:
    """Synchronous chunking: observe, generate a chunk, execute h actions, repeat.

    Transport adds one message each way per cycle, so the robot waits
    w = T_o + T_g + 2 t before each cycle's first action. How the cycle's h
    actions then take time is the execution mode:

    - measured: back to back, P = w + h e;
    - paced (openpi `Runtime`): the first step waited w and lasts max(T, w + e),
      the other h - 1 last max(T, e), for control period T;
    - period: actions on the absolute grid of period T: the request leaves at a
      tick, the cycle's first action starts at the first tick after the chunk
      arrives, P = ceil(w / T) T + h T.
    """
    T_g = denoise_steps * step
    w = observe + T_g + 2 * transport
    if mode == "paced":
        P = max(period, w + execute) + (h - 1) * max(period, execute)
        halt = w
    elif mode == "period":
        halt = math.ceil(w / period - 1e-12) * period
        P = halt + h * period
    else:
        halt = w
        P = halt + h * execute
    return ClosedForm(P / h, halt, 0.0, 0.0, P, h, f"synchronous, {mode}", 0.0, 0.0, {"T_g_ms": T_g})


def _overlap(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> float:
    tot = 0.0
    for s1, e1 in a:
        for s2, e2 in b:
            lo, hi = max(s1, s2), min(e1, e2)
            if hi > lo:
                tot += hi - lo
    return tot


@dataclass(frozen=True)
class _AFMCycle:
    """One AFM cycle's schedule, relative to X_0, the start of its first action."""

    observe_spans: list  # the next cycle's observe work (vision share and the rest)
    predictor_start: float | None
    observe_done: float  # the next cycle's first forward starts here
    period: float
    halting: bool


def _afm_cycle(o, g, e, h, n_eo, t, p, v, fire, gated, gen_bound) -> _AFMCycle:
    """Where the next cycle's observation falls (see `afm`). `gen_bound`: the
    server may still be generating this cycle when the early request arrives."""
    m = max(g, e)
    gen_done = (h - 1) * g - t if gen_bound else -math.inf  # this cycle's last forward ends
    last = (h - 1) * m + e  # this cycle's last action ends
    early = (h - n_eo - 1) * m + e + t  # the early request reaches the server
    pred_start = None
    if n_eo == 0 or (not fire and not gated):
        s = max(last + t, gen_done)
        spans = [(s, s + o)]
    elif not gated:
        s = max(early, gen_done)
        spans = [(s, s + o)]
    else:
        s = max(early, gen_done)
        pred_start = s + v
        if fire:
            spans = [(s, s + v), (s + v + p, s + o + p)]
        else:
            # norm_exceeded travels back; the client reads it after its last action
            # and sends a normal observation. The declined vision pass was the
            # gate's cost, not observation: it overlaps nothing in O_oe.
            again = max(last, s + v + p + t) + t
            spans = [(again, again + o)]
    done = spans[-1][1]
    period = max(done + g + t, last)
    return _AFMCycle(spans, pred_start, done, period, done + g + t >= last)


def _afm_regime(halting: bool, g: float, e: float, window_outlasts_observe: bool) -> str:
    if not halting:
        return "robot never halts: execution-bound"
    if g > e:
        return "generation slower than execution"
    if window_outlasts_observe:
        return "early-observation window longer than observe"
    return "paper regime"


def afm(
    observe: float,
    step: float,
    execute: float,
    h: int,
    n_eo: int = 0,
    transport: float = 0.0,
    predictor: float = 0.0,
    fire: bool = True,
    gated: bool = False,
    vision: float = 0.0,
    cancel_when_empty: bool = False,
) -> ClosedForm:
    """Exact steady state of AFM with early observation at N_eo, one accelerator.

    The cycle's h expert forwards (`step` each) run back to back after observe.
    Action i reaches the robot `transport` after its forward and executes once
    the previous action has finished. When the robot finishes action h-N_eo-1
    (N_eo = 0: the last action) the client sends the next observation; the
    server, which handles one message at a time, starts it once it has arrived
    and the cycle's generation is done. `fire` says whether that early
    observation goes ahead. With `gated` (AEO) the server first runs the
    vision share of observe (`vision`) and the `predictor`: on a pass the rest
    of observe follows; on a decline `norm_exceeded` travels back, and the
    client observes normally after its last action. With `cancel_when_empty`
    the client skips the early observation when no action has arrived for it
    to hold, which is every cycle once generation is slower than execution.

    Measured from the start X_0 of a cycle's first action, with m = max(g, e),
    action i starts at X_0 + i m, and the period is the later of the next
    cycle's first action being ready and this cycle's last action ending.

    Overlaps: O_ge is generation overlapping the execution of its own cycle's
    actions; O_oe is everything done for the next cycle (its observe, and any
    of its generation) while this cycle executes.

    T_action and T_halt are exact from the first cycle on. So are O_ge and O_oe
    while the robot halts every cycle; when it never halts (execution-bound)
    the overlaps here are the steady state that the timeline reaches after a
    transient of a few cycles.
    """
    o, g, e, t = observe, step, execute, transport
    m = max(g, e)
    held = (h - n_eo - 1) * m + e  # when the robot finishes the action before the early point
    if cancel_when_empty and n_eo and (h - n_eo) * g > held + 1e-9 * max(1.0, held):
        n_eo, gated, predictor, vision = 0, False, 0.0, 0.0  # nothing arrived to hold: no early observation
    cyc = _afm_cycle(o, g, e, h, n_eo, t, predictor, vision, fire, gated, gen_bound=True)
    if not cyc.halting:
        # Execution-bound: the accelerator has slack every cycle, so after a
        # transient it no longer waits on generation and the request alone sets
        # when the next observation starts.
        cyc = _afm_cycle(o, g, e, h, n_eo, t, predictor, vision, fire, gated, gen_bound=False)
    P = cyc.period
    # The next cycle's spans against the execution of four consecutive cycles.
    execs = {c: [(c * P + i * m, c * P + i * m + e) for i in range(h)] for c in (-1, 0, 1, 2)}
    everyone = [x for c in execs for x in execs[c]]
    others = [x for c in execs if c != 1 for x in execs[c]]
    gen = [(cyc.observe_done, cyc.observe_done + h * g)]
    O_ge = _overlap(gen, execs[1])
    observed = _overlap(cyc.observe_spans, everyone)
    O_oe = observed + _overlap(gen, others)
    early_went = bool(n_eo) and fire
    regime = _afm_regime(cyc.halting, g, e, early_went and observed < n_eo * e * (1 - 1e-12))
    return ClosedForm(
        P / h,
        P - h * e if cyc.halting else 0.0,
        O_ge,
        O_oe,
        P,
        h,
        regime,
        (h - 1) * min(g, e),
        (n_eo if early_went else 0) * e,
        {"T_g_ms": h * g, "predictor_start_ms": cyc.predictor_start},
    )


def mixture(a: ClosedForm, b: ClosedForm, q: float, regime: str = "") -> ClosedForm:
    """Expected steady state when each cycle is `a` with probability q, else `b`.

    Exact in expectation for AFM variants: a cycle's period depends only on its
    own early-observation decision.
    """
    mix = lambda x, y: q * x + (1 - q) * y  # noqa: E731
    return ClosedForm(
        mix(a.T_action_ms, b.T_action_ms),
        mix(a.T_halt_ms, b.T_halt_ms),
        mix(a.O_ge_ms, b.O_ge_ms),
        mix(a.O_oe_ms, b.O_oe_ms),
        mix(a.period_ms, b.period_ms),
        a.h,
        regime or f"expectation over early observation with probability {q:.4g}",
        None if a.paper_O_ge_ms is None else mix(a.paper_O_ge_ms, b.paper_O_ge_ms),
        None if a.paper_O_oe_ms is None else mix(a.paper_O_oe_ms, b.paper_O_oe_ms),
        {"q": q},
    )


def chunk_takeover(
    latency: float, work: float, transport: float, execute: float, chunk: int, overlap: int
) -> ClosedForm:
    """VLASH: the next inference starts when `overlap` actions of the chunk
    remain; its chunk takes over only when the current chunk has ended.

    `latency` is the whole round trip (transport both ways and `work`, the
    observe and generate time on the accelerator). Inference overlaps the
    current chunk's last `overlap` actions: that is O_oe (work for the next
    cycle during this one's execution); the robot halts for what is left.
    """
    window = overlap * execute
    halt = max(0.0, latency - window)
    P = chunk * execute + halt
    O_oe = max(0.0, min(work, window - transport))
    regime = "inference hidden by execution" if halt == 0 else "halts at chunk end"
    return ClosedForm(P / chunk, halt, 0.0, O_oe, P, chunk, regime)


def rtc(latency: float, work: float, transport: float, execute: float, s: int, d: int) -> ClosedForm:
    """RTC as the StreamingVLA paper reads it, with a fixed delay d: each cycle
    executes s actions; inference starts at the cycle boundary and must be
    ready after the d frozen actions, or the robot halts. The inference's
    accelerator time (`work`) overlapping those d actions is O_oe."""
    halt = max(0.0, latency - d * execute)
    P = s * execute + halt
    O_oe = max(0.0, min(work, d * execute - transport))
    return ClosedForm(P / s, halt, 0.0, O_oe, P, s, "fixed d")


def robot_stages_note(stages) -> Optional[str]:
    """Why a closed form does not apply to a profile whose robot does more than execute
    (`Stages.robot_stages`), or None."""
    extra = stages.robot_stages()
    return f"no closed form: the profile's robot stages {', '.join(extra)} cost apart" if extra else None
