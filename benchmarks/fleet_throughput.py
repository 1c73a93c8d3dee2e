"""Robot-actions per wall-second of the fleet simulator at 16 robots, per pipeline and batching policy.

Each measurement is a fresh `python` process that imports vlatime, builds a
fleet of `--robots` robots of one pipeline on the shipped default profile,
and simulates it (`vlatime.fleet.run.simulate_fleet`, metrics computed, event
logs without detail, as `vlatime fleet` runs) until every robot has executed
`--actions` actions; the rate is robots x actions over the time inside that
call, the best of `--repeat` processes. A one-robot fifo fleet is the
baseline (the single-robot simulator, whose clock can skip what nothing
interrupts). The shipped profile has no batch curves, so the batching
policies are costed `flat` (one pass whatever the batch): that changes what
a batch lasts, not what simulating it costs.

    .venv/bin/python benchmarks/fleet_throughput.py [--robots 16] [--actions 20000] [--repeat 3]

Writes benchmarks/results/fleet_throughput.json (with the CPU model, its
flags and the load averages before and after) and prints a table. The
target (issue 16): at least 10^5 robot-actions per second at 16 robots.
Timings are noisy on a shared machine: run it on a quiet one.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHILD = r"""
import json, sys, time
from vlatime.fleet.run import plan_fleet, simulate_fleet
from vlatime.fleet.schedulers import parse_batching
from vlatime.fleet.spec import parse_groups
from vlatime.profile.schema import load_profile
pipeline, policy, robots, actions = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
prof = load_profile()
plans = plan_fleet(parse_groups(pipeline), robots, prof, 20.0, "measured", 0.0, {}, 0)
t = time.perf_counter()
run = simulate_fleet(plans, prof, parse_batching(policy), actions, 0, batch_cost="flat")
dt = time.perf_counter() - t
print(json.dumps({"seconds": dt, "batch_mean": run.batch_mean, "T_action_ms": run.row()["T_action_ms"]}))
"""
PIPELINES = ("sync", "afm", "afm+aeo")
POLICIES = ("fifo", "static:4:5", "continuous")
TARGET = 1e5


def cpu() -> dict:
    """The CPU model and its flags, from /proc/cpuinfo (Linux), else what platform says."""
    info = {"model": platform.processor() or platform.machine(), "flags": []}
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return info
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name":
            info["model"] = value.strip()
        elif key.strip() == "flags":
            info["flags"] = value.split()
            break
    return info


def measure(pipeline: str, policy: str, robots: int, actions: int, repeat: int) -> dict:
    best = None
    for _ in range(repeat):
        out = subprocess.run(
            [sys.executable, "-c", CHILD, pipeline, policy, str(robots), str(actions)],
            capture_output=True,
            text=True,
            check=True,
            cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        d = json.loads(out.stdout.strip().splitlines()[-1])
        if best is None or d["seconds"] < best["seconds"]:
            best = d
    rate = robots * actions / best["seconds"]
    return {
        "pipeline": pipeline,
        "batching": policy,
        "robots": robots,
        "actions_per_robot": actions,
        "seconds": best["seconds"],
        "robot_actions_per_s": rate,
        "meets_target": rate >= TARGET,
        "batch_mean": best["batch_mean"],
        "T_action_ms": best["T_action_ms"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=16)
    ap.add_argument("--actions", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pipelines", nargs="+", default=list(PIPELINES))
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "fleet_throughput.json")
    a = ap.parse_args()
    load_before = os.getloadavg()
    rows = []
    for name in a.pipelines:
        cases = [("fifo", 1)] + [(p, a.robots) for p in POLICIES]
        for policy, robots in cases:
            actions = a.actions * (a.robots if robots == 1 else 1)  # the baseline: as many actions in all
            row = measure(name, policy, robots, actions, a.repeat)
            rows.append(row)
            print(
                f"{name:10s} {policy:12s} {robots:>3d} robots  {row['robot_actions_per_s']:>9.0f} robot-actions/s  "
                f"batch {row['batch_mean']:5.2f}",
                flush=True,
            )
    meta = {
        "cpu": cpu(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "simpy": __import__("importlib.metadata").metadata.version("simpy"),
        "date": time.strftime("%Y-%m-%d"),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "target_robot_actions_per_s": TARGET,
        "batch_cost": "flat",
        "profile": "paper-a800-pi05 (shipped default)",
    }
    sys.path.insert(0, str(ROOT))
    from vlatime.atomic import write_text

    write_text(a.out, json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
