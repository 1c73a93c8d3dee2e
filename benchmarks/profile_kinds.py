"""The same real runs predicted from each kind of profile: in-process and served.

For every committed validation folder, each pipeline's real run is predicted
twice: from the in-process profile the validation measured first
(`profile.json`: each model stage alone, in one process) and from the served
profile of its message pattern (`profile-served-<pattern>.json`: a real run
through the serving stack). Nothing runs for real here; the runs are read back.

    python benchmarks/profile_kinds.py [reports/validation/pi05-tiny ...]

Writes benchmarks/results/profile_kinds.json.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "profile_kinds.json"


def main(folders: list[Path]) -> None:
    from vlatime.profile.machine import machine_summary
    from vlatime.profile.schema import load_profile
    from vlatime.simulate.pipelines import pattern_of
    from vlatime.validate.realrun import pipeline_runs
    from vlatime.validate.run import check_pipeline

    out = {
        "what": "prediction errors of the committed real runs from the in-process and the served profiles",
        "machine": machine_summary(),
        "folders": {},
    }
    for folder in folders:
        v = json.loads((folder / "validation.json").read_text())
        execute = v["execute"]
        rows = {}
        for run, spec in pipeline_runs(folder):
            name, params = spec.pipeline, spec.params
            served = folder / f"profile-served-{pattern_of(name)}.json"
            row = {}
            base = folder / "profile.json"
            if not base.is_file():  # a validation given --profile: the base its runs were given
                base = Path(spec.profile)
            for kind, path in (("in-process", base), ("served", served)):
                c = check_pipeline(
                    run.name, name, params, run / "client.jsonl.gz", load_profile(path), execute, 10, (0, 0)
                )
                by = {r["metric"]: r for r in c.fidelity.rows}
                row[kind] = {m: by[m]["predicted_error"] for m in ("T_action_ms", "T_halt_ms")}
            rows[run.name] = row
            print(folder.name, run.name, row, file=sys.stderr)
        out["folders"][folder.name] = rows
    RESULTS.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    args = [Path(a) for a in sys.argv[1:]] or sorted(
        p for p in (ROOT / "reports" / "validation").iterdir() if p.is_dir()
    )
    main(args)
