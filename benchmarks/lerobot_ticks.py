"""Where lerobot's async client's replay lost time on pi05 tiny: whole idle ticks.

lerobot's client idles a whole control tick whenever its action queue is empty. This counts,
in a committed real run and in its replay, the gaps between two actions that are about one
tick long (40-60 ms at 20 Hz), against all halts, and the chunks the server computed.

The replay is run twice. `replay_before` takes a chunk the instant it reaches the client,
also during an action's execution, with its reply leg running to its delivery (the rule
before `Robot.when_stepped`): the chunk then queues the timestep in progress again, as the
live client, whose one thread ends an env.step before it takes a frame, never does.
`replay` is the simulator as it is.

    python benchmarks/lerobot_ticks.py [reports/validation/pi05-tiny]

Writes benchmarks/results/lerobot_ticks.json.
"""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager
from pathlib import Path
from unittest import mock

ROOT = Path(__file__).resolve().parents[1]


@contextmanager
def _taken_on_arrival():
    """The rule before: no wait for the step in progress, and no leg cut at the decoding."""
    from vlatime.runtime.convert import _Legs
    from vlatime.simulate.robot import Robot

    with (
        mock.patch.object(Robot, "when_stepped", lambda self: None),
        mock.patch.object(_Legs, "_in_step", lambda self, t: False),
    ):
        yield


def _row(r) -> dict:
    from vlatime.timeline.events import GENERATE
    from vlatime.timeline.metrics import executions

    w = executions(r.log, r.capture, r.fresh).wait_before[1:]
    a = r.log.arrays()
    chunks = len(set(a["obs"][a["stage"] == GENERATE].tolist()))
    return {
        "actions": int(w.size + 1),
        "T_action_ms": r.metrics.T_action_ms,
        "T_halt_ms": r.metrics.T_halt_ms,
        "halts": int((w > 0.5).sum()),
        "tick_long_gaps_40_60_ms": int(((w > 40) & (w < 60)).sum()),
        "gap_mean_ms": float(w.mean()),
        "chunks": chunks,
        "actions_per_chunk": (w.size + 1) / chunks,
    }


def main(folder: Path) -> None:
    from vlatime.profile.machine import machine_summary
    from vlatime.profile.schema import load_profile
    from vlatime.validate.fidelity import error
    from vlatime.validate.run import check_pipeline

    run = next(p for p in sorted((folder / "runs").iterdir()) if p.name.startswith("smolvla"))
    spec = json.loads((run / "spec.json").read_text())
    prof = load_profile(folder / "profile-served-chunk.json")

    def check():
        return check_pipeline(
            run.name, spec["pipeline"], spec["params"], run / "client.jsonl.gz", prof, "measured", 1, (0, 0)
        )

    with _taken_on_arrival():
        before = check()
    c = check()
    out = {"what": f"{folder.name}/{run.name}: gaps between actions, real run and replay", "machine": machine_summary()}
    out["measured"] = _row(c.measured)
    for name, r in (("replay_before", before.replay), ("replay", c.replay)):
        out[name] = _row(r)
        for m in ("T_action_ms", "T_halt_ms"):
            out[name][m.replace("_ms", "_error")] = error(out[name][m], out["measured"][m])
    for name in ("replay_before", "replay"):
        extra = out["measured"]["tick_long_gaps_40_60_ms"] - out[name]["tick_long_gaps_40_60_ms"]
        out[name]["extra_ticks_ms_per_action"] = extra * 50.0 / out["measured"]["actions"]
    (ROOT / "benchmarks" / "results" / "lerobot_ticks.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if sys.argv[1:] else ROOT / "reports" / "validation" / "pi05-tiny")
