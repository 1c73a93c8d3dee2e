"""Is what is left of a prediction's miss the machine's drift? The same validation, repeated and interleaved.

`vlatime validate` is run `--repeats` times on the same base profile, each time
measuring its served profiles afresh and then running the pipelines
(sync, afm: one of each message pattern), so every pipeline runs several times,
interleaved with the others and with the profile runs. For each run it records
the prediction's error, the error at run speed (the prediction with each stage
scaled to the run's own mean), and each stage's mean in the run and in the
served profile it was predicted from. A miss that is the machine's drift is
random in sign from one repeat to the next and goes away at run speed; a
systematic one keeps its sign.

    python benchmarks/drift_ab.py --preset tiny [--repeats 3] [--actions 200]

Writes benchmarks/results/drift_ab-<model>-<preset>.json with the machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results"


def _row(c, stages) -> dict:
    from vlatime.runtime import logs
    from vlatime.runtime.convert import to_run

    by = {r["metric"]: r for r in c.fidelity.rows}
    run = to_run(logs.read(Path(c.log)))
    means = {k: float(np.mean(v)) for k, v in run.durations.items()}
    prof = {k: float(getattr(stages, k).mean()) for k in means if getattr(stages, k, None) is not None}
    out = {"pipeline": c.label, "predicted_from": c.predicted_from}
    for m in ("T_action_ms", "T_halt_ms"):
        out[m] = by[m]["measured"]
        out[f"{m}_predicted_error"] = by[m]["predicted_error"]
        out[f"{m}_replay_error"] = by[m]["replay_error"]
        out[f"{m}_at_run_speed_error"] = by[m].get("at_run_speed_error")
    out["run_stage_ms"], out["profile_stage_ms"] = means, prof
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="pi05")
    ap.add_argument("--preset", default="tiny")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--actions", type=int, default=200)
    ap.add_argument("--pipelines", default="sync,afm")
    ap.add_argument("--execute", default="measured")
    ap.add_argument("--tag", default="", help="appended to the results file's name")
    ap.add_argument("--profile", default=None, help="the base (in-process) profile; default: measure one first")
    a = ap.parse_args()
    from vlatime.commands.validate import validate
    from vlatime.profile.machine import machine_summary
    from vlatime.profile.schema import load_profile
    from vlatime.simulate.pipelines import pattern_of

    work = Path(tempfile.mkdtemp(prefix="drift_ab-"))
    rows = []
    base = a.profile
    for r in range(a.repeats):
        v = validate(
            a.pipelines,
            a.model,
            a.preset,
            actions=a.actions,
            execute=a.execute,
            out=str(work / f"r{r}"),
            profile=base,
            seeds=10,
            seed=r,
        )
        base = base or str(work / "r0" / "profile.json")
        for c in v.checks:
            served = load_profile(work / f"r{r}" / f"profile-served-{pattern_of(c.pipeline)}.json")
            rows.append({"repeat": r, **_row(c, served.stages)})
            print(
                {
                    k: rows[-1][k]
                    for k in (
                        "repeat",
                        "pipeline",
                        "T_action_ms_predicted_error",
                        "T_action_ms_at_run_speed_error",
                        "T_halt_ms_predicted_error",
                    )
                },
                file=sys.stderr,
            )
    summary = {}
    for label in sorted({x["pipeline"] for x in rows}):
        xs = [x for x in rows if x["pipeline"] == label]
        summary[label] = {
            m: {"errors": [x[m] for x in xs], "signs": "".join("+" if x[m] > 0 else "-" for x in xs)}
            for m in (
                "T_action_ms_predicted_error",
                "T_halt_ms_predicted_error",
                "T_action_ms_at_run_speed_error",
                "T_halt_ms_at_run_speed_error",
                "T_action_ms_replay_error",
                "T_halt_ms_replay_error",
            )
        }
    out = {
        "what": f"{a.model} {a.preset}: validate --pipeline {a.pipelines} -n {a.actions} --execute {a.execute}, "
        f"{a.repeats} repeats, each measuring its served profiles afresh",
        "machine": machine_summary(),
        "summary": summary,
        "runs": rows,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    name = f"drift_ab-{a.model}-{a.preset}" + ("" if a.execute == "measured" else f"-{a.execute}") + a.tag
    (RESULTS / f"{name}.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
