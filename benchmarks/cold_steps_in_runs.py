"""Cold and warm env.steps in the committed validation runs: does a step after the robot idled
cost more in a real closed-loop run, as `shared_core_ab.py` finds on a bare loop?

For every robot client log of a validation report (`reports/validation/<name>/runs/*/`), each
executed action's step is cold when the robot's previous action ended at least `--gap-ms`
before it started (the first is cold), warm otherwise; the mean env.step (the client's `step`
records) of each class, and their ratio.

    python benchmarks/cold_steps_in_runs.py [--report reports/validation/pi05-tiny] [--gap-ms 1]

Writes benchmarks/results/cold_steps_in_runs-<report>.json with the machine it ran on (the
runs' own machine is in their log headers).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def split(log: Path, gap_ms: float) -> dict:
    from vlatime.runtime import logs
    from vlatime.runtime.convert import to_run

    records = list(logs.read(log))
    steps = np.array([r["ms"] for r in records if r.get("kind") == "step"])
    ex = sorted((e for e in to_run(records).events if e.stage == "execute"), key=lambda e: e.start)
    gaps = np.array([ex[0].start] + [b.start - a.end for a, b in zip(ex, ex[1:])])
    st = steps[: len(ex)]
    cold = gaps >= gap_ms
    out = {"steps": int(st.size), "cold": int(cold.sum())}
    if cold.any() and (~cold).any():
        out.update(
            cold_ms=float(st[cold].mean()),
            warm_ms=float(st[~cold].mean()),
            ratio=float(st[cold].mean() / st[~cold].mean()),
            gap_before_cold_ms=float(gaps[cold].mean()),
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--report", default=str(ROOT / "reports" / "validation" / "pi05-tiny"))
    ap.add_argument("--gap-ms", type=float, default=1.0)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from vlatime.profile.machine import machine_summary

    report = Path(args.report).resolve()
    runs = {p.parent.name: split(p, args.gap_ms) for p in sorted(report.glob("runs/*/client.jsonl.gz"))}
    for name, r in runs.items():
        if "ratio" in r:
            print(f"{name:28s} {r['cold']:4d} of {r['steps']} cold: env.step {r['cold_ms']:.2f} against "
                  f"{r['warm_ms']:.2f} ms warm, {r['ratio']:.3f}x")  # fmt: skip
    out = {"machine": machine_summary(), "report": str(report.relative_to(ROOT)), "gap_ms": args.gap_ms, "runs": runs}
    path = Path(__file__).parent / "results" / f"cold_steps_in_runs-{report.name}.json"
    path.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
