"""Interleaved A/B: what the network emulator's own work costs the robot that shares its core.

`vlatime validate --robots N --network PRESET` runs the network emulator
(`vlatime.validate.netem`, a websocket proxy) on the robots' cores: on two
cores, beside the robots on core 0. A real network spends none of the robot
computer's time, so whatever the proxy spends there is a bench artefact. This
runs one robot client (pi05 tiny, afm, robosuite Lift) against one server on
core 1, alternately:

- **A**: through the proxy pinned to the server's core (1),
- **B**: through the proxy pinned to the robot's core (0),

with the `loopback` link (no latency, 10 Gbit/s: the proxy's work, not the
link's time), A B B A ..., and compares each run's mean env.step and execute
span (the client's log) and T_action, as the median of the paired ratios B / A.

    python benchmarks/emulator_ab.py [--pairs 4] [--actions 200]

Writes benchmarks/results/emulator_ab.json with the machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).parent / "results" / "emulator_ab.json"


def one_run(folder: Path, server, profile: Path, proxy_core: int, actions: int, seed: int) -> dict:
    """One robot through the proxy on `proxy_core`: its mean env.step, execute span and T_action."""
    import subprocess

    from vlatime.runtime import logs
    from vlatime.runtime.client.client import ClientSpec
    from vlatime.runtime.convert import to_run
    from vlatime.simulate.network import load_network
    from vlatime.validate import supervise
    from vlatime.validate.netem import command

    folder.mkdir(parents=True)
    port = supervise.free_port()
    proxy = subprocess.Popen(
        command(port, server.uri, load_network("loopback"), str(folder / "netem.jsonl"), seed),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=supervise.pinned([proxy_core]),
    )
    try:
        supervise.wait_ready("127.0.0.1", port, 60, proxy)
        spec = ClientSpec(
            pipeline="afm",
            params={"h": 4},
            profile=str(profile),
            uri=f"ws://127.0.0.1:{port}",
            actions=actions,
            execute="measured",
            log=str(folder / "client.jsonl"),
            result=str(folder / "result.json"),
            cores=[0],
            seed=seed,
            wait_for_go=True,
        )
        (why,) = supervise.run_clients([spec], [folder], [0], 600)
        if why is not None:
            raise RuntimeError(why)
    finally:
        proxy.terminate()
        proxy.wait(timeout=10)
    records = list(logs.read(folder / "client.jsonl"))
    steps = [r["ms"] for r in records if r.get("kind") == "step"]
    run = to_run(records)
    return {
        "proxy_core": proxy_core,
        "env_step_ms": float(np.mean(steps)),
        "execute_ms": float(np.mean(run.durations["execute"])),
        "T_action_ms": run.metrics().T_action_ms,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=4)
    ap.add_argument("--actions", type=int, default=200)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from vlatime.profile.machine import machine_summary
    from vlatime.validate import supervise

    tmp = Path(tempfile.mkdtemp(prefix="vlatime-emulator-ab-"))
    profile = tmp / "profile.json"
    supervise.measure_profile("pi05", "tiny", profile, [1])
    port = supervise.free_port()
    server = supervise.ServerProcess(
        supervise.serve_command("pi05", "tiny", port, cores=[1]), "127.0.0.1", port, tmp / "server.stderr"
    )
    pairs = []
    server.start()
    try:
        for k in range(args.pairs):
            order = (1, 0) if k % 2 == 0 else (0, 1)
            got = {c: one_run(tmp / f"pair{k}-core{c}", server, profile, c, args.actions, k) for c in order}
            pairs.append({"A": got[1], "B": got[0]})
            print(f"pair {k}: A {got[1]}  B {got[0]}", file=sys.stderr)
    finally:
        server.stop()
    summary = {}
    for key in ("env_step_ms", "execute_ms", "T_action_ms"):
        r = np.array([p["B"][key] / p["A"][key] for p in pairs])
        summary[key] = {"ratio_median": float(np.median(r)), "range": [float(r.min()), float(r.max())],
                        "B_larger_share": float(np.mean(r > 1))}  # fmt: skip
    out = {"machine": machine_summary(), "settings": vars(args), "summary": summary, "pairs": pairs}
    RESULTS.write_text(json.dumps(out, indent=1) + "\n")
    for key, s in summary.items():
        print(f"{key}: B/A median {s['ratio_median']:.3f} (range {s['range'][0]:.3f}-{s['range'][1]:.3f}, "
              f"B larger in {100 * s['B_larger_share']:.0f}% of pairs)")  # fmt: skip


if __name__ == "__main__":
    main()
