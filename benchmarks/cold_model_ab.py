"""A/B of the cold-step model on one validation's real runs: each pipeline predicted from its
pattern's served profile with cold and warm steps apart (`execute_cold`), and from the same
runs' profile with every step in one `execute` (as before the model), against what it measured.

The served profiles are rebuilt from the report's own pattern runs (`runs/profile-<pattern>/`),
so the only difference between the arms is the split; each pipeline runs the report's actions
over `--seeds` seeds (its saliency trace where it decides on the model's outputs).

    python benchmarks/cold_model_ab.py [--report reports/validation/pi05-tiny] [--seeds 10]

Writes benchmarks/results/cold_model_ab-<report>.json with the machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--report", default=str(ROOT / "reports" / "validation" / "pi05-tiny"))
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    import vlatime.validate.served as served
    from vlatime.profile.machine import machine_summary
    from vlatime.profile.schema import load_profile
    from vlatime.runtime import logs
    from vlatime.runtime.convert import to_run
    from vlatime.simulate.pipelines import pattern_of
    from vlatime.simulate.run import run_label, simulate
    from vlatime.validate.realrun import pipeline_runs
    from vlatime.validate.run import with_saliency

    report = Path(args.report).resolve()
    base = load_profile(report / "profile.json")
    meta = json.loads((report / "validation.json").read_text())
    profiles = {}
    for pattern in ("chunk", "stream"):
        log = logs.stored(report / "runs" / f"profile-{pattern}" / "client.jsonl")
        split = served.from_runs(base, pattern, [log])
        keep, served.MIN_SPLIT_SAMPLES = served.MIN_SPLIT_SAMPLES, 10**9  # no split: every step one execute
        try:
            whole = served.from_runs(base, pattern, [log])
        finally:
            served.MIN_SPLIT_SAMPLES = keep
        profiles[pattern] = {"split": split, "one_execute": whole}
    rows = []
    for folder, spec in pipeline_runs(report):
        name, params = spec.pipeline, spec.params
        label = run_label(name, params)
        run = to_run(logs.read(logs.stored(folder / "client.jsonl")))
        p = with_saliency(name, params, run, folder)
        m = run.metrics()
        row = {"pipeline": label, "measured_T_action_ms": m.T_action_ms, "measured_T_halt_ms": m.T_halt_ms}
        for arm, prof in profiles[pattern_of(name)].items():
            ms = [simulate(name, prof, run.actions, s, p, execute=meta["execute"]).metrics for s in range(args.seeds)]
            for k in ("T_action_ms", "T_halt_ms"):
                v = float(np.mean([getattr(x, k) for x in ms]))
                row[f"{arm}_{k}"], row[f"{arm}_{k}_error"] = v, v / getattr(m, k) - 1 if getattr(m, k) > 0 else None
        rows.append(row)
        print(f"{label:32s} T_action: split {100 * row['split_T_action_ms_error']:+6.1f}%  one execute "
              f"{100 * row['one_execute_T_action_ms_error']:+6.1f}%")  # fmt: skip
    out = {"machine": machine_summary(), "report": str(report.relative_to(ROOT)), "seeds": args.seeds, "rows": rows}
    (Path(__file__).parent / "results" / f"cold_model_ab-{report.name}.json").write_text(
        json.dumps(out, indent=1) + "\n"
    )


if __name__ == "__main__":
    main()
