"""Which speed was each core at, run by run? The share of slow steps in a validation's runs,
against the prediction's miss.

This machine's cores switch between two speeds for seconds at a time (`core_speed.py`: a
fixed workload takes 1.7x as long in the slow state). A run of a few seconds, and the
pattern run its served profile was read from, each sample some share of slow time, and a
prediction then compares two speeds. Here each run's robot steps (env.step's own time, the
`step` records, on the robot's core) and the server's chunk or stream steps (`generate`
spans, on the server's core) are counted slow when they take more than `--slow` times the
fastest tenth of that kind of step in the whole report (cold steps cost less than that).
Beside each pipeline: its served profile's pattern-run shares, the median step at the fast
speed in both (a cause that slowed every step would move it), and the prediction's T_action
error from `fidelity.csv`. If the misses are the machine's state, the runs slower than their
profile (more slow steps) are the ones predicted short, and by about as much.

    python benchmarks/speed_states.py reports/validation/pi05-tiny [more report folders]

Writes benchmarks/results/speed_states.json with the machine it ran on.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _series(log: Path) -> dict[str, np.ndarray]:
    """The run's env.step times (`robot`) and its server steps (`server`: the generate spans of
    its most frequent job, so a report's chunk steps and stream steps are told apart)."""
    from vlatime.runtime import logs

    step, gen, jobs = [], [], {}
    for r in logs.read(log):
        if r.get("kind") == "step":
            step.append(float(r["ms"]))
        elif r.get("kind") == "span" and r["stage"] == "send" and r.get("job"):
            jobs[int(r["obs"])] = r["job"]
        elif r.get("kind") == "span" and r["proc"] == "server" and r["stage"] == "generate":
            gen.append((int(r.get("obs", -1)), (int(r["t1_ns"]) - int(r["t0_ns"])) / 1e6))
    kinds = [jobs.get(o, "chunk") for o, _ in gen]
    main = max(set(kinds), key=kinds.count) if kinds else None
    return {"robot": np.array(step), "server": np.array([d for (_, d), k in zip(gen, kinds) if k == main]), "job": main}


def _fast_level(xs: np.ndarray, bound: float):
    """The median of the steps at the fast speed (None without any)."""
    fast = xs[xs <= bound]
    return float(np.median(fast)) if fast.size else None


def report_states(folder: Path, slow: float) -> list[dict]:
    """One row per run of `folder`: its slow-step shares, the pattern's, the prediction's miss."""
    from vlatime.runtime import logs
    from vlatime.simulate.pipelines import pattern_of
    from vlatime.simulate.run import run_label
    from vlatime.validate.realrun import PATTERN_RUN_PREFIX, pipeline_runs

    runs = {p.name: _series(logs.stored(p / "client.jsonl")) for p in sorted((folder / "runs").glob("*/"))}
    base = {"robot": np.percentile(np.concatenate([s["robot"] for s in runs.values()]), 10)}
    for job in {s["job"] for s in runs.values()} - {None}:
        base[job] = np.percentile(np.concatenate([s["server"] for s in runs.values() if s["job"] == job]), 10)
    share, fast = {}, {}
    for n, s in runs.items():
        bounds = {"robot": slow * base["robot"], "server": slow * base.get(s["job"], np.inf)}
        share[n] = {k: float((s[k] > b).mean()) if s[k].size else None for k, b in bounds.items()}
        fast[n] = {k: _fast_level(s[k], b) for k, b in bounds.items()}
    errors = {}
    for r in csv.DictReader((folder / "fidelity.csv").open()):
        if r["metric"] == "T_action_ms":
            errors[r["pipeline"]] = float(r["predicted_error"])
    rows = []
    for run, spec in pipeline_runs(folder):
        name, label = run.name, run_label(spec.pipeline, spec.params)
        pattern = f"{PATTERN_RUN_PREFIX}{pattern_of(spec.pipeline)}"
        if pattern not in share:
            continue
        rows.append(
            {
                "report": folder.name,
                "pipeline": label,
                "run_slow_share": share[name],
                "profile_slow_share": share[pattern],
                "run_fast_ms": fast[name],
                "profile_fast_ms": fast[pattern],
                "T_action_predicted_error": errors.get(label),
            }
        )
    return rows


def _delta(row: dict, key: str) -> float:
    a, b = row["run_slow_share"][key], row["profile_slow_share"][key]
    return float("nan") if a is None or b is None else a - b


def _ratio(row: dict, key: str) -> float:
    a, b = row["run_fast_ms"][key], row["profile_fast_ms"][key]
    return float("nan") if not a or not b else a / b


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reports", nargs="+")
    ap.add_argument("--slow", type=float, default=1.45, help="a step slower than this x the fastest tenth is slow")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from vlatime.profile.machine import machine_summary

    rows = [row for f in args.reports for row in report_states(Path(f).resolve(), args.slow)]
    for row in rows:
        print(
            f"{row['report']:22s} {row['pipeline'][:30]:30s} slow share, run - profile: robot "
            f"{_delta(row, 'robot'):+.2f} server {_delta(row, 'server'):+.2f}; fast level run/profile: robot "
            f"{_ratio(row, 'robot'):.3f} server {_ratio(row, 'server'):.3f}; "
            f"predicted T_action {100 * row['T_action_predicted_error']:+6.1f}%"
        )
    err = np.array([r["T_action_predicted_error"] for r in rows])
    corr = {}
    for key in ("robot", "server"):
        d = np.array([_delta(r, key) for r in rows])
        ok = ~np.isnan(d)
        corr[key] = float(np.corrcoef(d[ok], err[ok])[0, 1]) if ok.sum() > 2 else None
    both = [r for r in rows if not np.isnan(_delta(r, "robot")) and not np.isnan(_delta(r, "server"))]
    x = np.array([[_delta(r, "robot"), _delta(r, "server"), 1.0] for r in both])
    y = np.array([r["T_action_predicted_error"] for r in both])
    coef = np.linalg.lstsq(x, y, rcond=None)[0]
    # How much of the misses' spread the two cores' slow spells account for (a description, not a model).
    r2 = 1 - float(((y - x @ coef) ** 2).sum() / ((y - y.mean()) ** 2).sum())
    out = {
        "what": "share of slow steps (over slow x the report's fastest tenth) in each run and its "
        "pattern run, against the prediction's T_action error",
        "machine": machine_summary(),
        "slow": args.slow,
        "correlation_with_error": corr,
        "least_squares": {"runs": len(both), "robot": coef[0], "server": coef[1], "intercept": coef[2], "r2": r2},
        "rows": rows,
    }
    print(json.dumps({"correlation_with_error": corr, "least_squares": out["least_squares"]}))
    (Path(__file__).parent / "results" / "speed_states.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
