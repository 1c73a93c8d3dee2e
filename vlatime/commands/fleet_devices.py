"""`vlatime fleet --device a800,l4`: the capacity table, one row per what-if device and policy
(`vlatime.fleet.devices`), as a table, JSON or CSV; `--out` writes every robot's rows to Parquet
with a `device` column."""

from __future__ import annotations

import json
import math

from vlatime.commands.rows import clean, csv_text
from vlatime.errors import VlatimeError


def _n(v, nd: int = 1) -> str:
    from vlatime.report.number_format import number

    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else number(v, nd)


def capacity_table(caps, targets) -> str:
    from vlatime.report.text import new_table, table_text

    first = next((c.study for c in caps if c.study is not None), None)
    what = f"{first.mix} on what-if devices, {first.actions} actions per robot" if first else "what-if devices"
    t = new_table(f"{what}: capacity under {' and '.join(map(str, targets))}, every robot")
    for col in ("device", "batching", "max batch", "capacity", "at", "T_action", "T_halt", "misses", "util", "batch"):
        t.add_column(col, justify="left" if col in ("device", "batching") else "right")
    notes = []
    for c in caps:
        for r in c.rows():
            if not r["fits"]:
                t.add_row(c.device, "-", "-", "does not fit", "-", "-", "-", "-", "-", "-")
                notes.append(f"{c.device}: {r['why']}")
                continue
            cap = r["capacity"]
            t.add_row(
                c.device, r["batching"], str(r["max_batch"]), "none" if cap is None else str(cap), str(r["robots_at"]),
                _n(r["T_action_ms"]), _n(r["T_halt_ms"]), _n(r["deadline_misses_per_100_actions"]),
                _n(r["accelerator_utilisation"], 3), _n(r["batch_mean"], 2),
            )  # fmt: skip
    legend = (
        "capacity: the largest fleet run that meets every target (none: not even the smallest); at: the fleet the "
        "numbers are for (the capacity, else the smallest);\nmax batch: the largest batch of the fleets' sizes the device's memory holds "
        "(a policy's batch is capped there); ms, means over robots and seeds\n"
    )
    return table_text(t) + legend + "".join(f"note: {n}\n" for n in notes)


def render_capacity(caps, targets, fmt: str) -> str:
    rows = [r for c in caps for r in c.rows()]
    if fmt == "json":
        clean_rows = [{k: clean(v) for k, v in r.items()} for r in rows]
        return json.dumps({"targets": [str(t) for t in targets], "capacity": clean_rows}, indent=2) + "\n"
    if fmt == "csv":
        return csv_text(rows)
    return capacity_table(caps, targets)


def device_text(req) -> str:
    """`vlatime fleet` with `--device`: every device's study, then the capacity table."""
    from vlatime.fleet.devices import device_capacity

    if req.plot is not None:
        raise VlatimeError("--plot charts one profile's fleets: give it without --device")
    if req.batch_cost != "measured":
        raise VlatimeError("--device costs batches with each device's predicted curves: give it without --batch-cost")
    if req.deterministic:
        raise VlatimeError("--device runs the devices' what-if profiles as drawn: give it without --deterministic")
    caps = device_capacity(
        req.device, req.pipeline, req.robots, list(req.targets), req.profile, list(req.batching), req.control_hz,
        req.execute, req.stagger, req.actions, req.seeds, req.params, req.network, req.robot_cores,
    )  # fmt: skip
    if req.out is not None:
        import pandas as pd

        from vlatime.atomic import write_bytes
        from vlatime.sweep.store import to_parquet_bytes

        frames = [c.study.table().assign(device=c.device) for c in caps if c.study is not None]
        if frames:
            meta = {"fleet_devices": {"devices": [c.device for c in caps], "targets": [str(t) for t in req.targets]}}
            write_bytes(req.out, to_parquet_bytes(pd.concat(frames, ignore_index=True), meta))
    return render_capacity(caps, req.targets, req.fmt)
