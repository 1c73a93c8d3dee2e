"""What a request's capture and send costs the robot, and the `send` stage's A/B on real runs.

1. In every committed run under `--logs` folders, the control thread's time in an action's
   span before its env.step (the span less the step), for actions whose span held a request's
   send against those that held none: the send's cost to the robot, paid before the step. This
   reads logs written before the send's end was stamped too.
2. On one validation's runs (`--report`, logged with the send's end): each pipeline predicted
   from its pattern's served profile with `send` and from the same profile without it (as
   before the stage), plain and at run speed (each stage at the run's own mean), against what
   it measured.

    python benchmarks/send_ab.py [--report reports/validation/pi05-tiny] [--seeds 10]

Writes benchmarks/results/send_ab-<report>.json with the machine it ran on.
"""

from __future__ import annotations

import argparse
import bisect
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def pre_step_overhead(path: Path) -> dict:
    """Mean ms of an action's span before its step, with a send in the span and without."""
    from vlatime.runtime import logs
    from vlatime.runtime.sends import OBSERVATION_JOBS

    steps, spans, sends = {}, [], []
    for r in logs.read(path):
        if r.get("kind") == "step":
            steps[int(r["action"])] = float(r["ms"])
        elif r.get("kind") == "span" and r["proc"] == "client" and r["stage"] == "execute":
            spans.append(r)
        elif (
            r.get("kind") == "span"
            and r["proc"] == "client"
            and r["stage"] == "send"
            and r.get("job") in OBSERVATION_JOBS
        ):
            sends.append(int(r["t0_ns"]))
    sends.sort()
    with_send, without = [], []
    for r in spans:
        ms = steps.get(int(r["action"]))
        if ms is None:
            continue
        over = (int(r["t1_ns"]) - int(r["t0_ns"])) / 1e6 - ms
        i = bisect.bisect_left(sends, int(r["t0_ns"]))
        (with_send if i < len(sends) and sends[i] <= int(r["t1_ns"]) else without).append(over)
    return {
        "actions_with_a_send": len(with_send),
        "with_send_ms": float(np.mean(with_send)) if with_send else None,
        "without_ms": float(np.mean(without)) if without else None,
        "extra_ms": float(np.mean(with_send) - np.mean(without)) if with_send and without else None,
    }


def _arms(report: Path, base):
    import vlatime.validate.served as served
    from vlatime.runtime import logs

    out = {}
    for pattern in ("chunk", "stream"):
        log = logs.stored(report / "runs" / f"profile-{pattern}" / "client.jsonl")
        with_send = served.from_runs(base, pattern, [log])
        if with_send.stages.send is None:
            raise SystemExit(f"{report}: its pattern runs logged no send's end (made before the send stage)")
        no_send = with_send.model_copy(update={"stages": with_send.stages.model_copy(update={"send": None})})
        out[pattern] = {"send": with_send, "no_send": no_send}
    return out


def _errors(name, params, run, prof, execute, seeds) -> dict:
    from vlatime.simulate.run import simulate
    from vlatime.validate.fidelity import at_run_speed, stage_drift

    m = run.metrics()
    drift = stage_drift(run.durations, prof.stages, run.idle_before, run.sends_in_actions)
    out = {}
    for what, p in (("predicted", prof), ("at_run_speed", at_run_speed(prof, drift))):
        ms = [simulate(name, p, run.actions, s, params, execute=execute).metrics for s in range(seeds)]
        for k in ("T_action_ms", "T_halt_ms"):
            v = float(np.mean([getattr(x, k) for x in ms]))
            out[f"{what}_{k}_error"] = v / getattr(m, k) - 1 if getattr(m, k) > 0 else None
    return out


def model_ab(report: Path, seeds: int) -> list[dict]:
    from vlatime.profile.schema import load_profile
    from vlatime.runtime import logs
    from vlatime.runtime.convert import to_run
    from vlatime.simulate.pipelines import pattern_of
    from vlatime.simulate.run import run_label
    from vlatime.validate.realrun import pipeline_runs
    from vlatime.validate.run import with_saliency

    base = load_profile(report / "profile.json")
    meta = json.loads((report / "validation.json").read_text())
    arms = _arms(report, base)
    rows = []
    for folder, spec in pipeline_runs(report):
        name, label = spec.pipeline, run_label(spec.pipeline, spec.params)
        run = to_run(logs.read(logs.stored(folder / "client.jsonl")))
        p = with_saliency(name, spec.params, run, folder)
        row = {"pipeline": label, "sends": len(run.durations.get("send", [])), "in_actions": run.sends_in_actions}
        for arm, prof in arms[pattern_of(name)].items():
            row[arm] = _errors(name, p, run, prof, meta["execute"], seeds)
        rows.append(row)
        s, n = row["send"], row["no_send"]
        print(f"{label:32s} T_halt at run speed: send {100 * (s['at_run_speed_T_halt_ms_error'] or 0):+6.1f}%  "
              f"none {100 * (n['at_run_speed_T_halt_ms_error'] or 0):+6.1f}%", file=sys.stderr)  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--report", default=str(ROOT / "reports" / "validation" / "pi05-tiny"))
    ap.add_argument("--logs", nargs="*", default=sorted(str(p) for p in (ROOT / "reports" / "validation").iterdir()))
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from vlatime.profile.machine import machine_summary
    from vlatime.runtime import logs

    overhead = {}
    for folder in map(Path, args.logs):
        for run in sorted((folder / "runs").glob("*/")):
            if (run / "client.jsonl.gz").exists() or (run / "client.jsonl").exists():
                overhead[f"{folder.name}/{run.name}"] = pre_step_overhead(logs.stored(run / "client.jsonl"))
    report = Path(args.report).resolve()
    out = {
        "machine": machine_summary(),
        "pre_step_overhead": overhead,
        "report": str(report.relative_to(ROOT)),
        "seeds": args.seeds,
        "rows": model_ab(report, args.seeds),
    }
    (Path(__file__).parent / "results" / f"send_ab-{report.name}.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
