"""The fleet validation report: real fleets against the fleet simulator, in one folder.

    index.md, index.html   the machine and the cores, then one row per fleet (T_action and T_halt of
                           the fleet: measured, replay, predicted, the errors; the server's batches),
                           then per fleet one row per robot
    fidelity.csv           one row per fleet, robot (empty: the fleet) and metric: measured, replay,
                           predicted (mean, min, max over seeds), the errors
    <fleet>/trace.json     Chrome trace of the real fleet's first seconds: one track group per robot,
                           the server's batches on the accelerator's track
    fleet.json             what was run, the targets met, the cores, the files
    runs/                  the raw logs (each robot's client log, the server's, the emulator's)

Files are written one by one, atomically; the runs stay as they were written.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import pandas as pd

from vlatime import __version__
from vlatime.atomic import write_manifest, write_text
from vlatime.manifest import VALIDATION
from vlatime.report.document import Document
from vlatime.report.trace import TRACE_TRACKS, span_event
from vlatime.simulate.run import slug
from vlatime.validate.fidelity import TARGETS

#: How much of a fleet's start its trace holds, ms.
TRACE_MS = 3000.0


def _pct(x: Optional[float]) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return "inf" if math.isinf(x) else f"{100 * x:+.1f}%"


def _n(x: Optional[float], nd: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def _cell(r: dict, column: str) -> str:
    return f"{_n(r[column])} ({_pct(r[column + '_error'])})"


def _batches_text(batches: dict) -> str:
    """The server's batches, e.g. 'observe 1.8 (max 2), expert_step_chunk 1.9 (max 2)'; fifo: '-'."""
    kinds = {k: v for k, v in batches.items() if k != "lane_busy"}
    return ", ".join(f"{k} {v['mean_size']:.2f} (max {v['largest']})" for k, v in kinds.items()) or "-"


def summary_table(fleets) -> pd.DataFrame:
    """One row per fleet: its T_action and T_halt (robot means), measured, replay and predicted."""
    out = []
    for f in fleets:
        by = {r["metric"]: r for r in f.rows() if r["robot"] is None}
        row = {"pipeline": f.pipeline, "batching": f.batching, "robots": f.robots, "network": f.network or "-"}
        for m, short in (("T_action_ms", "T_action"), ("T_halt_ms", "T_halt")):
            row[f"{short} measured (ms)"] = _n(by[m]["measured"])
            row[f"{short} replay (ms)"] = _cell(by[m], "replay")
            row[f"{short} predicted (ms)"] = _cell(by[m], "predicted")
            if "at_robot_speed" in by[m]:
                row[f"{short} at robot speed (ms)"] = _cell(by[m], "at_robot_speed")
        row["mean batch per pass (server)"] = _batches_text(f.batches)
        row["lane busy"] = _pct(f.batches["lane_busy"]).lstrip("+") if "lane_busy" in f.batches else "-"
        row["load"] = f"{f.load_before:.2f} -> {f.load_after:.2f}"
        out.append(row)
    return pd.DataFrame(out)


def robot_table(f) -> pd.DataFrame:
    """One row per robot of a fleet, and the fleet's."""
    rows: dict = {}
    for r in f.rows():
        key = "fleet" if r["robot"] is None else str(r["robot"])
        rows.setdefault(key, {"robot": key})
        if r["metric"] in ("T_action_ms", "T_halt_ms", "staleness_p95_ms"):
            short = r["metric"].removesuffix("_ms")
            rows[key][f"{short} measured"] = _n(r["measured"])
            rows[key][f"{short} replay"] = _cell(r, "replay")
            rows[key][f"{short} predicted"] = _cell(r, "predicted")
            if "at_robot_speed" in r:
                rows[key][f"{short} at robot speed"] = _cell(r, "at_robot_speed")
    for c in f.checks:
        rows[str(c.robot)]["start (ms)"] = _n(c.start_ms, 1)
        rows[str(c.robot)]["stages vs profile"] = ", ".join(
            f"{k} {_pct(d)}"
            for k, d in c.drift.items()
            if k in ("observe", "expert_step", "expert_step_chunk", "execute")
        )
    rows["fleet"].update({"start (ms)": "-", "stages vs profile": "-"})
    return pd.DataFrame(list(rows.values()))


def fidelity_frame(fleets) -> pd.DataFrame:
    return pd.DataFrame(
        [
            {"fleet": f.label, "pipeline": f.pipeline, "batching": f.batching, "robots": f.robots, **r}
            for f in fleets
            for r in f.rows()
        ]
    )


def fleet_trace(f, until_ms: float = TRACE_MS) -> dict:
    """The real fleet's Chrome trace: robot i's spans on process 10 + i (a track per stage), the
    server's batches on the accelerator's process (a track per lane), from the first robot's start."""
    from vlatime.runtime import logs
    from vlatime.runtime.convert import to_run

    events: list[dict] = [{"ph": "M", "name": "process_name", "pid": 1, "tid": 0, "args": {"name": "accelerator"}}]
    for c in f.checks:
        pid = 10 + c.robot
        events.append({"ph": "M", "name": "process_name", "pid": pid, "tid": 0, "args": {"name": f"robot {c.robot}"}})
        events += [
            {"ph": "M", "name": "thread_name", "pid": pid, "tid": tid, "args": {"name": name}}
            for name, tid in TRACE_TRACKS.items()
        ]
        for sp in to_run(logs.read(c.log)).events:
            if sp.start + c.start_ms < until_ms:
                ev = span_event(sp)
                ev.update(pid=pid, ts=(sp.start + c.start_ms) * 1000.0)
                events.append(ev)
    t0 = f.window_ns[0]
    if f.server_log:
        lanes: dict[str, int] = {}
        for r in logs.read(f.server_log):
            if r.get("kind") != "batch" or not t0 <= int(r["t0_ns"]) < t0 + until_ms * 1e6:
                continue
            if r["lane"] not in lanes:
                lanes[r["lane"]] = len(lanes) + 1
                events.append(
                    {"ph": "M", "name": "thread_name", "pid": 1, "tid": lanes[r["lane"]], "args": {"name": r["lane"]}}
                )
            tid = lanes[r["lane"]]
            events.append(
                {
                    "name": f"{r['pass']} x{r['size']}",
                    "cat": "accelerator",
                    "ph": "X",
                    "ts": (int(r["t0_ns"]) - t0) / 1e3,
                    "dur": (int(r["t1_ns"]) - int(r["t0_ns"])) / 1e3,
                    "pid": 1,
                    "tid": tid,
                    "args": {"members": r["members"]},
                }
            )
    return {"traceEvents": events, "displayTimeUnit": "ms", "otherData": {"tool": "vlatime", "fleet": f.label}}


def _machine() -> str:
    from vlatime.profile.machine import machine_summary

    m = machine_summary()
    return f"{m['cpu']} ({m['cores']} cores; flags {', '.join(m['flags']) or 'none of note'})"


def _cores(v) -> str:
    n = len(v.cores.get("robots") or ()) or 1
    return f"{n} core{'s' * (n > 1)}"


def _intro(v, doc: Document) -> None:
    doc.h(1, f"vlatime fleet validation: {v.model} {v.preset}, --execute {v.execute}")
    link = f", every frame through the network emulator as `{v.network}`" if v.network else ""
    doc.p(
        f"Real fleets of robot clients (each its own process running robosuite Lift, {v.actions} actions) on one "
        f"policy server (`vlatime serve --batching`){link}, against the fleet simulator. Machine: {_machine()}. "
        f"Cores: the server on {v.cores.get('server')}, the robots on {v.cores.get('robots')}"
        + (" (and the emulator with them)" if v.network else "")
        + f": the N robots share {_cores(v)} for their env.steps, which a real fleet's robots (a computer each) "
        "do not. "
        f"`replay`: each robot's single-robot replay from its own stage durations; `predicted`: robot i of the "
        f"fleet simulator (started when the real robot started, same batching{', same link' if v.network else ''}, "
        f"the robots' env.steps sharing {_cores(v)} as on this machine: `vlatime.fleet.host`) on `{v.profile}` "
        "(served, with its batch curves) over seeds; `at robot speed`: the prediction with a computer per robot "
        "and the robots' env.steps at the mean speed the robots ran them, which takes out the host model. "
        "`stages vs profile`: each robot's stages against the served profile's (a "
        "server stage under batching holds its batch's cost too). Targets: replay within "
        f"{100 * TARGETS['replay']['T_action_ms']:g}% / {100 * TARGETS['replay']['T_halt_ms']:g}% and prediction "
        f"within {100 * TARGETS['predicted']['T_action_ms']:g}% / {100 * TARGETS['predicted']['T_halt_ms']:g}% on "
        f"T_action / T_halt. vlatime {__version__}."
    )


def write_fleet_validation(v) -> list[str]:
    """Write the report of `v` (`vlatime.validate.fleet.FleetValidation`) into its folder."""
    root = Path(v.out)
    root.mkdir(parents=True, exist_ok=True)
    doc, files = Document(), []
    _intro(v, doc)
    doc.h(2, "Fleets")
    if v.fleets:
        doc.table(summary_table(v.fleets))
    for label, why in v.failures.items():
        doc.p(f"`{label}` did not complete: {why}")
    frame = fidelity_frame(v.fleets) if v.fleets else pd.DataFrame()
    write_text(root / "fidelity.csv", frame.to_csv(index=False, float_format="%.10g"))
    files.append("fidelity.csv")
    doc.h(2, "Per fleet")
    for f in v.fleets:
        s = slug(f.label)
        doc.h(3, f.label)
        doc.table(robot_table(f))
        (root / s).mkdir(parents=True, exist_ok=True)
        write_text(root / s / "trace.json", json.dumps(fleet_trace(f), separators=(",", ":")))
        files.append(f"{s}/trace.json")
        doc.links([(f"{s}/trace.json", "trace.json", f"Chrome trace of the fleet's first {TRACE_MS / 1000:g} s")])
    files += ["index.md", "index.html", "fleet.json"]
    write_text(root / "index.md", doc.markdown())
    write_text(root / "index.html", doc.html(f"vlatime fleet validation: {v.model} {v.preset}"))
    summary = {
        "tool": "vlatime",
        "version": __version__,
        "model": v.model,
        "preset": v.preset,
        "execute": v.execute,
        "actions": v.actions,
        "profile": v.profile,
        "network": v.network,
        "cores": v.cores,
        "fleets": {
            f.label: {
                "pipeline": f.pipeline,
                "batching": f.batching,
                "robots": f.robots,
                "replay": f.meets("replay"),
                "predicted": f.meets("predicted"),
                "batches": f.batches,
                "load": [f.load_before, f.load_after],
                "predicted_from": f.predicted_from,
            }
            for f in v.fleets
        },
        "failures": v.failures,
        "files": sorted(files),
    }
    write_text(root / "fleet.json", json.dumps(summary, indent=2) + "\n")
    write_manifest(root, VALIDATION)
    v.files = sorted(files)
    return v.files
