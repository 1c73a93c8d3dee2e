"""Text renderings of simulation results: rich tables, JSON and CSV.

Kept apart from the CLI so notebooks and scripts get the same output. rich is
imported by the table renderings only, so JSON and CSV output load none of it
(`vlatime simulate --format json` is on the CLI's fast path).
"""

from __future__ import annotations

import io
import json
from typing import TYPE_CHECKING, Sequence

from vlatime.report.number_format import number
from vlatime.simulate.pipelines import PIPELINES
from vlatime.simulate.run import SimResult

if TYPE_CHECKING:  # pragma: no cover
    from rich.console import Console
    from rich.table import Table


def new_table(title: str) -> Table:
    """An empty rich table with `title`."""
    from rich.table import Table

    return Table(title=title)


def _console(buf: io.StringIO) -> Console:
    from rich.console import Console

    return Console(file=buf, width=140, force_terminal=False, color_system=None, highlight=False)


def table_text(t: Table) -> str:
    """`t` as plain text, 140 columns wide (the width of every vlatime table)."""
    buf = io.StringIO()
    _console(buf).print(t)
    return buf.getvalue()


def single_table(r: SimResult) -> str:
    """One run's metrics as a rich table, the closed form beside them."""
    m, c = r.metrics, r.closed_form
    t = new_table(
        f"{r.label} on {r.profile}: {m.actions} actions, {m.cycles} cycles, seed {r.seed}"
        + (", deterministic" if r.deterministic else "")
        + (f", over {r.network}" if r.network else "")
        + f", {r.engine} engine"
    )
    t.add_column("metric")
    t.add_column("simulated", justify="right")
    t.add_column("closed form", justify="right")
    g, sm, sa = m.idle_gap_ms, m.staleness_ms, m.staleness_actions
    rows = [
        ("T_action (ms per action)", number(m.T_action_ms), number(c.T_action_ms if c else None)),
        ("T_halt (ms idle per cycle)", number(m.T_halt_ms), number(c.T_halt_ms if c else None)),
        ("O_ge (ms per cycle)", number(m.O_ge_ms), number(c.O_ge_ms if c else None)),
        ("O_oe (ms per cycle)", number(m.O_oe_ms), number(c.O_oe_ms if c else None)),
        ("T_o, T_g, T_p (ms per cycle)", f"{m.T_o_ms:.2f} / {m.T_g_ms:.2f} / {m.T_p_ms:.2f}", "-"),
        ("halts per 100 actions", number(m.halts_per_100_actions), "-"),
        ("idle gap p50 / p95 / max (ms)", f"{g['p50']:.2f} / {g['p95']:.2f} / {g['max']:.2f}", "-"),
        ("staleness mean / p95 (ms)", f"{sm['mean']:.2f} / {sm['p95']:.2f}", "-"),
        ("staleness mean / p95 (actions)", f"{sa['mean']:.2f} / {sa['p95']:.2f}", "-"),
        ("accelerator utilisation", f"{m.accelerator_utilisation:.3f}", "-"),
        ("startup (ms to first action)", number(m.startup_ms), "-"),
    ]
    for row in rows:
        t.add_row(*row)
    buf = io.StringIO()
    _console(buf).print(t)
    return buf.getvalue()


def _engines(results: Sequence[SimResult]) -> str:
    """Which engines ran the runs, e.g. 'vector engine (smolvla: simpy)'."""
    used = [r.engine for r in results]
    main = max(set(used), key=used.count)
    others = [f"{r.label}: {r.engine}" for r in results if r.engine != main]
    return f"{main} engine" + (f" ({', '.join(others)})" if others else "")


def comparison(results: Sequence[SimResult]) -> str:
    """Several runs in the layout of Table 1, speedups against sync h=5."""
    # pandas only for the comparison and CSV: a single run prints without it.
    from vlatime.report.tables import comparison_table

    df = comparison_table(results)
    r0 = results[0]
    t = new_table(
        f"All pipelines on {r0.profile}: {r0.metrics.actions} actions, seed {r0.seed}"
        + (", deterministic" if r0.deterministic else "")
        + (f", over {r0.network}" if r0.network else "")
        + "; speedups against sync h=5; "
        + _engines(results)
    )
    for col, just in [
        ("pipeline", "left"),
        ("T_action (ms)", "right"),
        ("closed form", "right"),
        ("T_halt (ms)", "right"),
        ("closed form ", "right"),
        ("halts/100", "right"),
        ("staleness (ms)", "right"),
        ("accel util", "right"),
    ]:
        t.add_column(col, justify=just)
    for row in df.itertuples(index=False):
        t.add_row(
            row.pipeline,
            f"{row.T_action_ms:.2f} ({row.T_action_speedup:.2f}x)",
            number(row.closed_T_action_ms),
            f"{row.T_halt_ms:.2f} ({number(row.T_halt_speedup)}x)",
            number(row.closed_T_halt_ms),
            f"{row.halts_per_100_actions:.1f}",
            f"{row.staleness_ms_mean:.1f}",
            f"{row.accelerator_utilisation:.2f}",
        )
    buf = io.StringIO()
    _console(buf).print(t)
    return buf.getvalue()


def to_csv(results: Sequence[SimResult]) -> str:
    """One CSV row per run: `SimResult.to_dict` flattened (`idle_gap_ms.p50`, ...)."""
    import pandas as pd

    rows = []
    for r in results:
        d = r.to_dict()
        d["params"] = json.dumps(d["params"], sort_keys=True)
        rows.append(d)
    df = pd.json_normalize(rows, sep=".")
    return df.to_csv(index=False, float_format="%.10g")


def render(results: Sequence[SimResult], fmt: str, single: bool) -> str:
    """What `vlatime simulate` prints: `fmt` table, json or csv, of one run or of several."""
    if fmt == "json":
        obj = results[0].to_dict() if single else [r.to_dict() for r in results]
        return json.dumps(obj, indent=2) + "\n"
    if fmt == "csv":
        return to_csv(results)
    return single_table(results[0]) if single else comparison(results)


def pipelines(fmt: str = "table") -> str:
    """Every registered pipeline with its parameters and their defaults."""
    if fmt == "json":
        obj = [
            {
                "pipeline": name,
                "summary": cls.summary,
                "rules": cls.rules,
                "source": cls.source,
                "params": {k: f.default for k, f in cls.Params.model_fields.items()},
            }
            for name, cls in PIPELINES.items()
        ]
        return json.dumps(obj, indent=2) + "\n"
    t = new_table("vlatime pipelines (set parameters with --set key=value)")
    t.add_column("pipeline", no_wrap=True)
    t.add_column("scheduling rules (source)")
    t.add_column("parameters (defaults)")
    for name, cls in PIPELINES.items():
        ps = ", ".join(
            f"{k}={f.default:.4g}" if isinstance(f.default, float) else f"{k}={f.default}"
            for k, f in cls.Params.model_fields.items()
        )
        from rich.markup import escape

        # Escaped: rich would read "[openpi ...]" as a style tag and drop it.
        t.add_row(name, escape(f"{cls.rules} [{cls.source}]"), ps)
    buf = io.StringIO()
    _console(buf).print(t)
    return buf.getvalue()


def sweep(sw, fmt: str = "table") -> str:
    """A sweep as a rich table, JSON (a list of rows) or CSV."""
    df = sw.table
    if fmt == "json":
        return df.to_json(orient="records", indent=2) + "\n"
    if fmt == "csv":
        return df.to_csv(index=False, float_format="%.10g")
    what = f"{sw.key} x latency" if sw.kind == "scale" else sw.key
    t = new_table(f"Sweep of {what} on {sw.profile}")
    for col in (
        "pipeline",
        what,
        "T_action (ms)",
        "closed form",
        "T_halt (ms)",
        "closed form ",
        "O_oe (ms)",
        "staleness (ms)",
    ):
        t.add_column(col, justify="left" if col == "pipeline" else "right")
    for d in df.to_dict("records"):
        t.add_row(
            d["pipeline"],
            f"{d[sw.key]:g}" if isinstance(d[sw.key], float) else str(d[sw.key]),
            f"{d['T_action_ms']:.2f}",
            number(d["closed_T_action_ms"]),
            f"{d['T_halt_ms']:.2f}",
            number(d["closed_T_halt_ms"]),
            f"{d['O_oe_ms']:.2f}",
            f"{d['staleness_ms_mean']:.1f}",
        )
    buf = io.StringIO()
    _console(buf).print(t)
    return buf.getvalue()


# -- the profiler's output (`vlatime profile`) --------------------------------------------
# Rendered at the terminal's width, as the command printed them before they moved here.


def _render(table: Table) -> str:
    from rich.console import Console

    buf = io.StringIO()
    Console(file=buf).print(table)
    return buf.getvalue()


def _param_count(n: int) -> str:
    return f"{n / 1e9:.2f} B" if n >= 1e9 else f"{n / 1e6:.2f} M" if n >= 1e6 else f"{n:,}"


def describe_table(d: dict, fmt: str = "table") -> str:
    """A policy's parameter and token counts per component (`components.describe`), as a table or JSON."""
    if fmt == "json":
        return json.dumps(d, indent=2) + "\n"
    t = new_table(
        f"{d['model']} ({d['preset']}): {_param_count(d['params'])} parameters (vision + VLM + expert; predictor apart)"
    )
    for col, just in (("component", "left"), ("params", "right"), ("tokens", "right"), ("detail", "left")):
        t.add_column(col, justify=just)
    for name, c in d["components"].items():
        extra = ", ".join(f"{k} {v}" for k, v in c.items() if k not in ("params", "tokens"))
        t.add_row(name, f"{c['params']:,}", str(c["tokens"]), extra)
    return _render(t)


def profile_summary(profile, rows: Sequence[dict], path, fmt: str = "table") -> str:
    """A measured profile's per-stage summary (`profile.measure.summary` rows) and where it was written."""
    if fmt == "json":
        return json.dumps({"path": str(path), "profile": profile.name, "stages": list(rows)}, indent=2) + "\n"
    hw = profile.hardware
    why = f" ({hw.dtype_reason})" if hw.dtype_reason else ""
    t = new_table(f"{profile.name}: {hw.accelerator}, {hw.threads} threads, {hw.dtype}{why} -> {path}")
    for col in ("stage", "n", "median ms", "p90 ms", "CV", "1st warm-up ms"):
        t.add_column(col, justify="left" if col == "stage" else "right", no_wrap=True)
    for r in rows:
        w = r["first_warmup_ms"]
        t.add_row(
            r["stage"],
            str(r["n"]),
            f"{r['median_ms']:.2f}",
            f"{r['p90_ms']:.2f}",
            f"{r['cv']:.3f}",
            "-" if w is None else f"{w:.2f}",
        )
    return _render(t)


# -- validation --------------------------------------------------------------------------


def validation(v, fmt: str = "table") -> str:
    """A validation's fidelity summary: a rich table, or JSON."""
    from vlatime.report.validation import fidelity_frame, summary_table

    if fmt == "json":
        frame = fidelity_frame(v.checks) if v.checks else None
        rows = [] if frame is None else json.loads(frame.to_json(orient="records"))
        return json.dumps({"out": str(v.out), "rows": rows, "failures": v.failures}, indent=2) + "\n"
    t = new_table(f"Validation of {v.model} {v.preset} (--execute {v.execute}, {v.actions} actions): {v.out}")
    df = summary_table(v.checks) if v.checks else None
    if df is not None:
        for col in df.columns:
            t.add_column(col, justify="left" if col in ("pipeline", "load") else "right")
        for row in df.itertuples(index=False):
            t.add_row(*map(str, row))
    for label, why in v.failures.items():
        t.add_row(label, f"failed: {why}", *[""] * (len(t.columns) - 2))
    buf = io.StringIO()
    _console(buf).print(t)
    return buf.getvalue() + f"report: {v.out / 'index.html'}\n"


def fleet_validation(v, fmt: str = "table") -> str:
    """A fleet validation's summary (one row per fleet): a rich table, or JSON."""
    from vlatime.report.fleet_validation import fidelity_frame, summary_table

    if fmt == "json":
        rows = json.loads(fidelity_frame(v.fleets).to_json(orient="records")) if v.fleets else []
        return json.dumps({"out": str(v.out), "rows": rows, "failures": v.failures}, indent=2) + "\n"
    t = new_table(f"Fleets of {v.model} {v.preset} (--execute {v.execute}, {v.actions} actions each): {v.out}")
    df = summary_table(v.fleets) if v.fleets else None
    if df is not None:
        for col in df.columns:
            t.add_column(col, justify="right" if "(ms)" in col or col == "robots" else "left")
        for row in df.itertuples(index=False):
            t.add_row(*map(str, row))
    for label, why in v.failures.items():
        t.add_row(label, f"failed: {why}", *[""] * max(0, len(t.columns) - 2))
    buf = io.StringIO()
    _console(buf).print(t)
    return buf.getvalue() + f"report: {v.out / 'index.html'}\n"
