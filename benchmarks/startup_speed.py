"""Are the cores slower in the minutes after a policy server starts? `core_speed.py`'s fixed
workload on both cores, right after `vlatime serve` came up, against the same with no fresh
server, interleaved (control, server, control, server, ...).

A validation measures its served profiles first, in the minutes after its server built the
model; if building (gigabytes of fresh memory on a virtual machine) leaves the machine slow
for a while, every prediction of the folder is read from a slow spell and misses one way.
Each phase probes for `--seconds`; its share of slow half-second bins (a bin whose median is
over 1.3x the fastest tenth of all bins) is reported per third of the phase. The server idles
while the probe runs: what is measured is the machine, not the server's work.

    python benchmarks/startup_speed.py [--preset small] [--pairs 2] [--seconds 100]

Writes benchmarks/results/startup_speed-<model>-<preset>.json with the machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROBE = Path(__file__).parent / "core_speed.py"


def probe(seconds: float) -> dict[int, list]:
    """(monotonic s, ms) of the fixed workload on each core, both at once."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cores = sorted(os.sched_getaffinity(0))
    cmd = [sys.executable, str(PROBE), "--probe"]
    procs = {
        c: subprocess.Popen([*cmd, str(c), str(seconds)], stdout=subprocess.PIPE, env=env, text=True) for c in cores
    }
    return {c: json.loads(p.communicate()[0]) for c, p in procs.items()}


def bins(series: dict[int, list]) -> dict[int, np.ndarray]:
    t0 = min(s[0][0] for s in series.values())
    out = {}
    for c, s in series.items():
        t = np.array([x[0] for x in s]) - t0
        ms = np.array([x[1] for x in s])
        idx = (t // 0.5).astype(int)
        out[c] = np.array([np.median(ms[idx == i]) for i in range(idx.max() + 1) if np.any(idx == i)])
    return out


def with_server(model: str, preset: str, seconds: float) -> dict[int, list]:
    from vlatime.validate.supervise import ServerProcess, free_port, serve_command

    port = free_port()
    log = Path("/tmp") / f"startup_speed-{port}.stderr"
    server = ServerProcess(
        serve_command(model, preset, port, cores=[1], dtype="fp32", log=None), "127.0.0.1", port, log
    )
    server.start()
    try:
        return probe(seconds)
    finally:
        server.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="pi05")
    ap.add_argument("--preset", default="small")
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=100.0)
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from vlatime.profile.machine import machine_summary

    phases = []
    for _ in range(a.pairs):
        phases.append(("control", bins(probe(a.seconds))))
        phases.append(("after server start", bins(with_server(a.model, a.preset, a.seconds))))
    fastest = {c: np.percentile(np.concatenate([b[c] for _, b in phases]), 10) for c in phases[0][1]}
    rows = []
    for what, b in phases:
        row = {"phase": what}
        for c, x in b.items():
            thirds = np.array_split(x > 1.3 * fastest[c], 3)
            row[f"core{c}_slow_share_by_third"] = [float(t.mean()) for t in thirds]
        rows.append(row)
        print(json.dumps(row))
    out = {
        "what": f"slow half-second bins of core_speed's workload, after `vlatime serve --model {a.model} --preset "
        f"{a.preset}` came up against no fresh server, {a.pairs} interleaved pairs of {a.seconds:g} s",
        "machine": machine_summary(),
        "rows": rows,
    }
    name = f"startup_speed-{a.model}-{a.preset}.json"
    (Path(__file__).parent / "results" / name).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
