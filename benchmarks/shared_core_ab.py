"""What an env.step costs a core when robots share it: interleaved A/B on one core.

`vlatime validate --robots N` runs N robot clients on one core here, and the
fleet simulator shares that core among their env.steps (`vlatime.fleet.host`,
processor sharing) from the execute time one robot measured alone. That holds
only if a step's work on the core is the same alone and shared. Two ways it may
not be, each an arm here, all on one core, interleaved in short phases because
this machine's cores change speed for seconds at a time (core_speed.py):

- **gaps**: one process stepping with an idle gap before each step (a robot
  waiting for its reply) against the same process stepping back to back;
- **shared**: K processes stepping back to back on the core at once against
  one alone.

Each step records its wall time and its thread's CPU time (`time.thread_time`,
what the core spent on it). Phases alternate A B A B ...; each arm's effect is
the median over phase pairs of the ratio B / A of the phase's mean CPU time per
step, with the share of pairs where B was the larger.

    python benchmarks/shared_core_ab.py [--pairs 8] [--phase-s 2.5] [--gap-ms 20] [--share 2,4] [--core 0] [--out NAME]

Writes benchmarks/results/shared_core_ab.json (or NAME.json) with the machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results" / "shared_core_ab.json"
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS")


def worker(core: int, seconds: float, gap_ms: float, start_at: float) -> None:
    """Step Lift with random commands for `seconds` from `start_at` (time.time), a gap before each
    step; prints one JSON line: the steps' wall and CPU ms."""
    os.sched_setaffinity(0, [core])
    from vlatime.components.lift import LiftExecution

    lift = LiftExecution(seed=os.getpid())
    rng = np.random.default_rng(os.getpid())
    for _ in range(5):
        lift.step(np.zeros(lift.action_dim))
    while time.time() < start_at:
        time.sleep(0.001)
    wall, cpu = [], []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        if gap_ms > 0:
            time.sleep(gap_ms / 1e3)
        a = rng.uniform(-0.3, 0.3, lift.action_dim)
        t0, c0 = time.perf_counter(), time.thread_time()
        lift.step(a)
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.thread_time() - c0) * 1e3)
    print(json.dumps({"wall": wall, "cpu": cpu}), flush=True)


def phase(core: int, procs: int, seconds: float, gap_ms: float) -> dict:
    """`procs` workers on `core` at once for `seconds`: the mean wall and CPU ms per step over all."""
    env = {**os.environ, **{v: "1" for v in THREAD_VARS}, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    start_at = time.time() + 6.0  # every worker built and warm before any steps
    cmd = [sys.executable, __file__, "--worker", str(core), str(seconds), str(gap_ms), str(start_at)]
    ps = [subprocess.Popen(cmd, stdout=subprocess.PIPE, env=env, text=True) for _ in range(procs)]
    outs = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in ps]
    wall = np.concatenate([o["wall"] for o in outs])
    cpu = np.concatenate([o["cpu"] for o in outs])
    return {
        "procs": procs,
        "gap_ms": gap_ms,
        "steps": int(cpu.size),
        "wall_ms": float(wall.mean()),
        "cpu_ms": float(cpu.mean()),
    }


def arm(core: int, pairs: int, seconds: float, a: tuple[int, float], b: tuple[int, float]) -> dict:
    """Phases of A and B (procs, gap) alternating, A B B A A B ...: the paired CPU ratios B / A."""
    rows = []
    for k in range(pairs):
        order = (a, b) if k % 2 == 0 else (b, a)
        got = {arm_: phase(core, arm_[0], seconds, arm_[1]) for arm_ in order}
        rows.append({"A": got[a], "B": got[b]})
        print(f"pair {k}: A cpu {got[a]['cpu_ms']:.2f} ms, B cpu {got[b]['cpu_ms']:.2f} ms", file=sys.stderr)
    ratios = np.array([r["B"]["cpu_ms"] / r["A"]["cpu_ms"] for r in rows])
    return {
        "A": {"procs": a[0], "gap_ms": a[1]},
        "B": {"procs": b[0], "gap_ms": b[1]},
        "cpu_ratio_median": float(np.median(ratios)),
        "cpu_ratio_range": [float(ratios.min()), float(ratios.max())],
        "B_larger_share": float(np.mean(ratios > 1.0)),
        "A_cpu_ms_median": float(np.median([r["A"]["cpu_ms"] for r in rows])),
        "B_cpu_ms_median": float(np.median([r["B"]["cpu_ms"] for r in rows])),
        "B_wall_ms_median": float(np.median([r["B"]["wall_ms"] for r in rows])),
        "pairs": rows,
    }


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        core, seconds, gap, start_at = sys.argv[2:6]
        return worker(int(core), float(seconds), float(gap), float(start_at))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=12)
    ap.add_argument("--phase-s", type=float, default=2.5)
    ap.add_argument("--gap-ms", default="20", help="idle gaps to try, ms, comma-separated")
    ap.add_argument("--share", default="2,4")
    ap.add_argument("--core", type=int, default=0)
    ap.add_argument("--out", default="shared_core_ab")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from vlatime.profile.machine import machine_summary

    arms = {}
    for g in (float(x) for x in args.gap_ms.split(",") if x):
        arms[f"gap_{g:g}ms"] = arm(args.core, args.pairs, args.phase_s, (1, 0.0), (1, g))
    for k in (int(x) for x in args.share.split(",") if x):
        arms[f"shared_{k}"] = arm(args.core, args.pairs, args.phase_s, (1, 0.0), (k, 0.0))
    out = {"machine": machine_summary(), "settings": vars(args), "arms": arms}
    (RESULTS.parent / f"{args.out}.json").write_text(json.dumps(out, indent=1) + "\n")
    for name, r in arms.items():
        print(
            f"{name}: CPU per step B/A median {r['cpu_ratio_median']:.3f} "
            f"(range {r['cpu_ratio_range'][0]:.3f}-{r['cpu_ratio_range'][1]:.3f}, B larger in "
            f"{100 * r['B_larger_share']:.0f}% of pairs); A {r['A_cpu_ms_median']:.2f} ms, B {r['B_cpu_ms_median']:.2f} ms"
        )


if __name__ == "__main__":
    main()
