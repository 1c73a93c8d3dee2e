"""The robot's sends in a live run's log: each observation's request, from its capture to
its having been written to the socket on the control thread (the profile's `send`)."""

from __future__ import annotations

import bisect

#: The jobs whose request carries an observation the client captured.
OBSERVATION_JOBS = ("chunk", "guided_chunk", "stream", "post")


def _first_sends(other: list) -> list[tuple[int, int, int]]:
    """(capture, sent, written) in ns of each observation's first request: a log that stamped
    the send once, as before the send's end was logged, has none. Resends are the link's."""
    capture: dict[int, int] = {}
    for r in other:
        if r["proc"] == "client" and r["stage"] == "capture":
            capture.setdefault(int(r.get("obs", -1)), int(r["t0_ns"]))
    out, seen = [], set()
    for r in sorted(other, key=lambda r: r["t0_ns"]):
        if r["proc"] != "client" or r["stage"] != "send" or r.get("job") not in OBSERVATION_JOBS:
            continue
        obs, t0, t1 = int(r.get("obs", -1)), int(r["t0_ns"]), int(r["t1_ns"])
        if obs in seen or t1 <= t0 or capture.get(obs, t0 + 1) > t0:
            continue
        seen.add(obs)
        out.append((capture[obs], t0, t1))
    return out


def send_costs(other: list, ms) -> list[float]:
    """Each observation's `send`: from its capture to its request having been written to
    the socket, on the control thread."""
    return [ms(t1) - ms(cap) for cap, _, t1 in _first_sends(other)]


def sends_in_actions(other: list, execs: list) -> int:
    """How many of the sends `send_costs` measures began inside an action's span."""
    spans = sorted((int(r["t0_ns"]), int(r["t1_ns"])) for r in execs)
    starts = [a for a, _ in spans]
    n = 0
    for _, t, _ in _first_sends(other):
        i = bisect.bisect_right(starts, t) - 1
        n += i >= 0 and t < spans[i][1]
    return n
