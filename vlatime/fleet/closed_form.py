"""The closed form of N identical robots on one fifo server, with constant latencies.

The robots run a pipeline whose cycle is a closed loop of two passes
(`Pipeline.cycle_passes`): the client asks, the server runs observe (o ms)
and, the instant it ends, the generation (G ms), W = o + G in all; the
client then spends Z ms before its next request reaches the server (the
chunk's or the last action's transport, the cycle's actions, the request's
transport). Alone, one cycle takes C1 = W + Z (the pipeline's own closed
form). On a fifo lane shared with N - 1 others, whose passes queue in the
order they ask, robot i starting at i s:

1. **Never contended** (any execution mode). If no two robots' passes ever
   overlap, every robot runs its one-robot schedule shifted by its start,
   so its numbers are the one-robot closed form. One cycle's passes fill
   [a, a + W] of every period C1, so robots i and j never overlap when
   (j - i) s mod C1 lies in [W, C1 - W], for every pair: for k = 1..N-1.

2. **Packed starts** (`measured` execution, where Z does not depend on when
   the chunk arrives). With ((N - 2) W + o) / (N - 1) < s <= W, robot i asks
   after robot i - 1's generation was queued and no later than its turn, so
   the first round is served in order, back to back: robot i's passes end
   at i W + W (after the first request's transport). From then on:

   - if C1 >= N W, robot 0 is back after robot N - 1 is done, and each robot
     finds the lane free: every cycle lasts C1, the robots W apart, and the
     one-robot numbers hold from each robot's second cycle on;
   - if (N - 1) W + o < C1 <= N W, the server never idles and serves the
     robots in turn: robot r's next request (at its passes' end + Z) comes
     after robot r - 1's generation was queued (Z > (N - 2) W + o) and before
     its own turn (Z <= (N - 1) W), so the order of the first round repeats.
     Every cycle lasts N W: T_action = N W / h, and the robot waits N W - C1
     longer per cycle than alone, so T_halt = T_halt(alone) + N W - C1. The
     overlaps are the one-robot ones: the wait falls before observe, while
     the robot is idle.

   In short, cycle = max(C1, N W) wherever C1 > (N - 1) W + o.

Beyond that (deeper saturation, or other starts) requests overtake
generations in the queue (a robot's observe runs before the generation of
the robot ahead of it), the order of service changes from round to round,
and no closed form is claimed: `fleet_closed_form` says why not.
"""

from __future__ import annotations

from typing import Optional, Sequence

from vlatime.fleet.spec import RobotPlan
from vlatime.profile.schema import Stages
from vlatime.simulate.closed_form import ClosedForm
from vlatime.simulate.pipelines import PIPELINES


def _shifted(single: ClosedForm, regime: str, extra: dict) -> ClosedForm:
    return ClosedForm(
        single.T_action_ms,
        single.T_halt_ms,
        single.O_ge_ms,
        single.O_oe_ms,
        single.period_ms,
        single.h,
        regime,
        extra=extra,
    )


def _never_contended(n: int, s: float, W: float, C1: float, tol: float) -> bool:
    return all(W - tol <= (k * s) % C1 <= C1 - W + tol for k in range(1, n))


def fleet_closed_form(
    plans: Sequence[RobotPlan],
    stages: Stages,
    policy: str,
    stagger: Optional[float],
    concurrent: bool = False,
) -> tuple[Optional[ClosedForm], str]:
    """The closed form of the fleet `plans` (see the module docstring), or None and why it does not apply.

    `stages` are the run's (constant) stages, `policy` the batching policy,
    `stagger` the offset between consecutive starts (None: random starts).
    """
    if policy != "fifo":
        return None, f"the closed form is fifo's, not {policy}'s"
    if concurrent:
        return None, "the profile lets stages overlap on the accelerator"
    if stagger is None:
        return None, "the robots start at random times"
    p0 = plans[0]
    if not all(p.same_as(p0) for p in plans):
        return None, "the robots are not identical"
    cls = PIPELINES[p0.pipeline]
    passes = cls.cycle_passes(stages, p0.params)
    if passes is None:
        return None, f"{p0.pipeline}'s cycle is not one observe pass and one generation pass in a closed loop"
    single = cls.closed_form(stages, p0.params, p0.execution)
    if single is None:
        return None, f"{p0.pipeline} has no one-robot closed form here"
    n, s = len(plans), stagger
    o, G = passes
    W, C1 = o + G, single.period_ms
    extra = {"W_ms": W, "C1_ms": C1, "robots": n}
    tol = 1e-9 * max(1.0, C1)
    if n == 1:
        return _shifted(single, "one robot", extra), ""
    if _never_contended(n, s, W, C1, tol):
        return _shifted(single, "never contended: every robot runs alone, shifted by its start", extra), ""
    packed = ((n - 2) * W + o) / (n - 1) + tol < s <= W + tol
    if not packed or p0.execution.mode != "measured":
        return None, "the robots' starts let their passes collide in an order no closed form covers"
    if C1 >= n * W - tol:
        return _shifted(single, "spaced by the server: each robot's cycle as alone, W apart", extra), ""
    if C1 > (n - 1) * W + o + tol:
        P = n * W
        return (
            ClosedForm(
                P / single.h,
                single.T_halt_ms + P - C1,
                single.O_ge_ms,
                single.O_oe_ms,
                P,
                single.h,
                "round robin: the server never idles, each cycle lasts N W",
                extra=extra,
            ),
            "",
        )
    return None, f"{n} robots saturate the server past one generation (C1 <= (N - 1) W + o): requests overtake"
