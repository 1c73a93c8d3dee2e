"""`vlatime fleet`: check the outputs, run the fleets (`vlatime.fleet.fleet`), draw, write, render.

The table shows one row per policy and fleet size (means over the seeds);
JSON has every run with every robot; CSV one row per run; `--out` writes one
row per robot per run to Parquet.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

from vlatime.atomic import check_writable, write_bytes
from vlatime.commands.rows import clean, csv_text
from vlatime.errors import VlatimeError
from vlatime.fleet.study import DEFAULT_ACTIONS, FleetStudy, fleet
from vlatime.report.number_format import number

FORMATS = ("table", "json", "csv")


@dataclass(frozen=True)
class FleetRequest:
    """`vlatime fleet`'s options, before any check (`fleet_text` checks them)."""

    pipeline: str
    robots: str = "1..16"
    profile: Any = None
    control_hz: Optional[float] = None
    execute: str = "measured"
    batching: Sequence[str] = ("fifo",)
    batch_cost: str = "measured"
    stagger: str = "0"
    targets: Sequence[str] = ()
    actions: int = DEFAULT_ACTIONS
    seeds: str = "1"
    params: Optional[Mapping[str, Any]] = None
    deterministic: bool = False
    fmt: str = "table"
    plot: Optional[str | os.PathLike] = None
    out: Optional[str | os.PathLike] = None
    network: Optional[str] = None
    robot_cores: Optional[int] = None
    device: Optional[str] = None


def _check_outputs(req: FleetRequest) -> None:
    if req.fmt not in FORMATS:
        raise VlatimeError(f"unknown --format value {req.fmt!r}; valid: {', '.join(FORMATS)}")
    if req.plot is not None:
        from vlatime.report.plots.chart import check_format

        check_format(req.plot)
        check_writable(req.plot)
    if req.out is not None:
        if not str(req.out).lower().endswith(".parquet"):
            raise VlatimeError(f"--out writes Parquet: use a .parquet file, not {os.path.basename(req.out)!r}")
        check_writable(req.out)
        from vlatime.checks import require

        require("pyarrow", "sweep")


def fleet_text(req: FleetRequest) -> str:
    """Everything `vlatime fleet` does, returning what it prints. Every option is
    checked, the outputs' paths included, before the first fleet runs."""
    _check_outputs(req)
    if req.device is not None:
        from vlatime.commands.fleet_devices import device_text

        return device_text(req)
    study = fleet(
        req.pipeline,
        req.robots,
        req.profile,
        req.control_hz,
        req.execute,
        list(req.batching),
        req.batch_cost,
        req.stagger,
        list(req.targets),
        req.actions,
        req.seeds,
        req.params,
        req.deterministic,
        network=req.network,
        robot_cores=req.robot_cores,
    )
    if req.plot is not None:
        from vlatime.report.plots.fleet import fleet_chart

        fleet_chart(study).save(req.plot)
    if req.out is not None:
        from vlatime.sweep.store import to_parquet_bytes

        write_bytes(req.out, to_parquet_bytes(study.table(), {"fleet": describe(study)}))
    return render(study, req.fmt)


def describe(study: FleetStudy) -> dict:
    """What the study ran, as JSON-ready values."""
    return {
        "pipeline": study.mix,
        "profile": study.profile,
        "robots": study.sizes,
        "batching": study.batchings,
        "seeds": study.seeds,
        "actions": study.actions,
        "targets": [str(t) for t in study.targets],
        **study.settings,
    }


def render(study: FleetStudy, fmt: str) -> str:
    """The study as a table, JSON or CSV (see the module docstring)."""
    if fmt == "json":
        runs = [
            {
                **{k: clean(v) for k, v in r.row().items()},
                "robots_detail": [{k: clean(v) for k, v in m.row().items()} for m in r.robots],
            }
            for r in study.runs
        ]
        obj = {"fleet": describe(study), "capacity": study.capacity(), "runs": runs, "notes": study.notes()}
        return json.dumps(obj, indent=2) + "\n"
    if fmt == "csv":
        return csv_text(study.rows())
    return table(study) + capacity_lines(study)


def _spread(row: Mapping[str, Any], key: str, seeds: int) -> str:
    if seeds < 2:
        return number(row[key], 2)
    return f"{number(row[key], 1)} ({number(row[f'{key}.p10'], 1)}-{number(row[f'{key}.p90'], 1)})"


def table(study: FleetStudy) -> str:
    """One row per policy and size: means over robots and seeds (10-90% across seeds in brackets)."""
    from vlatime.report.text import new_table, table_text

    seeds = len(study.seeds)
    s = study.settings
    stagger = "random" if s["stagger"] == "random" else f"{s['stagger']:g} ms"
    cost = "" if s["batch_cost"] == "measured" else f", batches costed {s['batch_cost']}"
    t = new_table(
        f"{study.mix} on {study.profile}: {study.actions} actions per robot, {s['control_hz']:g} Hz, "
        f"execute {s['execute']}, stagger {stagger}{cost}, {seeds} seed{'s' if seeds > 1 else ''}"
        + (", deterministic" if s["deterministic"] else "")
        + (f", over {s['network']}" if "network" in s else "")
        + (f", robots' env.steps on {s['robot_cores']} shared core(s)" if "robot_cores" in s else "")
    )
    rows = study.summary()
    closed = any(not math.isnan(r["closed_form.T_action_ms"]) for r in rows)
    cols = ["batching", "robots", "T_action", "T_halt", "worst", "misses", "stale p95", "queue", "util", "batch"]
    cols += ["closed T_action"] if closed else []
    cols += ["meets"] if study.targets else []
    for c in cols:
        t.add_column(c, justify="left" if c == "batching" else "right")
    for r in rows:
        cells = [r["batching"], str(r["robots"]), _spread(r, "T_action_ms", seeds), _spread(r, "T_halt_ms", seeds)]
        cells += [number(r["worst.T_halt_ms"]), number(r["deadline_misses_per_100_actions"], 1)]
        cells += [number(r["staleness_ms.p95"], 1), f"{number(r['queue_ms.mean'], 1)}/{number(r['queue_ms.p95'], 1)}"]
        cells += [number(r["accelerator_utilisation"], 3), number(r["batch_mean"], 2)]
        cells += [number(r["closed_form.T_action_ms"])] if closed else []
        cells += ["\u2713" if r["meets"] else "\u2717"] if study.targets else []
        t.add_row(*cells)
    band = " (10-90% across seeds in brackets)" if seeds > 1 else ""
    return table_text(t) + (
        f"ms, means over robots and seeds{band}; worst: the worst robot's T_halt; misses: control ticks "
        "without a new action per 100 actions;\nqueue: mean/p95 wait for the accelerator per pass; "
        "util: accelerator utilisation; batch: pieces per iteration\n"
    )


def capacity_lines(study: FleetStudy) -> str:
    """The capacity under the targets, per policy, and the notes."""
    lines = []
    if study.targets:
        goal = " and ".join(map(str, study.targets))
        for b, n in study.capacity().items():
            what = f"{n} robot{'s' if n != 1 else ''}" if n is not None else "no fleet size run meets it"
            lines.append(f"capacity ({goal}, every robot): {b}: {what}")
    lines += [f"note: {n}" for n in study.notes()]
    return "".join(f"{ln}\n" for ln in lines)
