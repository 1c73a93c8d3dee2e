"""The fleet simulator's host model against real fleets: each robot a computer of its own,
against the robots' env.steps sharing the one core they ran on (`vlatime.fleet.host`).

For every fleet of a committed fleet validation without a network (its robots' logs, its served
profiles and batch curves), robot i of the fleet simulator starts when the real robot started,
under the same batching, over `--seeds` seeds, once with `robot_cores=None` and once with the
robots' cores; the T_action error of each against the robots' mean.

    python benchmarks/fleet_host_model.py [--report reports/fleet/pi05-tiny] [--seeds 5]

Writes benchmarks/results/fleet_host_model.json with the machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).parent / "results" / "fleet_host_model.json"
FLEETS = (("sync", "chunk", {"h": 4, "chunk": 4}, "sync-h-4-chunk-4"), ("afm", "stream", {"h": 4}, "afm-h-4"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--report", default=str(ROOT / "reports" / "fleet" / "pi05-tiny"))
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from vlatime.profile.machine import machine_summary
    from vlatime.profile.schema import load_profile
    from vlatime.runtime import logs
    from vlatime.runtime.convert import to_run
    from vlatime.validate.fleetcheck import predict, served_curves, starts

    root = Path(args.report)
    cores = len(json.loads((root / "fleet.json").read_text())["cores"]["robots"])
    base = load_profile(root / "profile.json")
    rows = []
    for batching in ("fifo", "continuous"):
        for pipeline, pattern, params, folder in FLEETS:
            prof = served_curves(load_profile(root / "runs" / batching / f"profile-served-{pattern}.json"), base)
            for n in (1, 2, 4):
                x = root / "runs" / folder / batching / f"x{n}"
                runs = [to_run(logs.read(x / f"robot-{i}" / "client.jsonl.gz")) for i in range(n)]
                measured = float(np.mean([r.metrics().T_action_ms for r in runs]))
                row = dict(pipeline=pipeline, batching=batching, robots=n, measured_ms=measured)
                for name, rc in (("own_computer", None), ("shared_cores", cores)):
                    fl = predict(pipeline, params, prof, batching, starts(runs), min(r.actions for r in runs),
                                 "measured", None, args.seeds, rc)  # fmt: skip
                    p = float(np.mean([[r.metrics.T_action_ms for r in f.robots] for f in fl]))
                    row[f"{name}_ms"], row[f"{name}_error"] = p, p / measured - 1
                rows.append(row)
                print(f"{pipeline} {batching} N={n}: measured {measured:.2f} ms, a computer each "
                      f"{100 * row['own_computer_error']:+.1f}%, sharing {cores} core(s) "
                      f"{100 * row['shared_cores_error']:+.1f}%")  # fmt: skip
    out = {"machine": machine_summary(), "report": str(root.relative_to(ROOT)), "robot_cores": cores, "rows": rows}
    RESULTS.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
