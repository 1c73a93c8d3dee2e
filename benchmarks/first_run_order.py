"""Is the first real run after the server starts slower? Each validation's chunk pattern run
(its served profile's, the first client after the server came up) against its sync run (the
same pipeline, minutes later, on the same server).

The chunk pipelines' plain predictions in a folder all share that first run's speed, so a
start-up slowness (the server's fresh memory, a cold cache) would make them one-signed from
folder to folder. Per folder: the median observe (the server's core) and the median env.step
(the robot's core) of the first run over the sync run's.

    python benchmarks/first_run_order.py reports/validation/pi05-tiny [more validation folders]

Writes benchmarks/results/first_run_order.json with the machine it ran on.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def medians(log: Path) -> tuple[float, float]:
    from vlatime.runtime import logs

    observe, steps = [], []
    for r in logs.read(logs.stored(log)):
        if r.get("kind") == "span" and r["proc"] == "server" and r["stage"] == "observe":
            observe.append((int(r["t1_ns"]) - int(r["t0_ns"])) / 1e6)
        elif r.get("kind") == "step":
            steps.append(float(r["ms"]))
    return float(np.median(observe)), float(np.median(steps))


def main(folders: list[str]) -> None:
    sys.path.insert(0, str(ROOT))
    from vlatime.profile.machine import machine_summary

    rows = []
    for folder in map(Path, folders):
        first, later = folder / "runs" / "profile-chunk", sorted((folder / "runs").glob("sync*/"))
        if not first.is_dir() or not later:
            continue
        (o1, s1), (o2, s2) = medians(first / "client.jsonl"), medians(later[0] / "client.jsonl")
        rows.append({"folder": str(folder), "observe_ratio": o1 / o2, "step_ratio": s1 / s2})
        print(f"{str(folder)[-40:]:40s} first run / sync: observe {o1 / o2:.3f}  env.step {s1 / s2:.3f}")
    summary = {
        k: {"slower": sum(r[k] > 1 for r in rows), "of": len(rows), "median": float(np.median([r[k] for r in rows]))}
        for k in ("observe_ratio", "step_ratio")
    }
    print(json.dumps(summary))
    out = {
        "what": "first run after the server's start (the chunk pattern run) over the sync run",
        "machine": machine_summary(),
        "summary": summary,
        "rows": rows,
    }
    (Path(__file__).parent / "results" / "first_run_order.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
