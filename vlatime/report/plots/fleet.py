"""Fleet charts: what a fleet's size does to its robots, one line per batching policy.

Four panels against the number of robots: T_action and T_halt (means over
the robots; the worst robot's T_halt dotted), deadline misses at the control
rate, and the accelerator's utilisation. Each line is the mean over the
seeds, with the 10-90% spread across seeds as a band; the fifo closed form,
where it covers a point, is marked with a cross.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from vlatime.report.plots.chart import Chart, new_figure
from vlatime.report.plots.style import BASE_FONT, SERIES_COLOURS

if TYPE_CHECKING:  # pragma: no cover
    from vlatime.fleet.study import FleetStudy

PANELS = (
    ("T_action_ms", "T_action (ms per action)"),
    ("T_halt_ms", "T_halt (ms idle per cycle)"),
    ("deadline_misses_per_100_actions", "deadline misses per 100 actions"),
    ("accelerator_utilisation", "accelerator utilisation"),
)
_CLOSED = {"T_action_ms": "closed_form.T_action_ms", "T_halt_ms": "closed_form.T_halt_ms"}


def fleet_chart(study: FleetStudy) -> Chart:
    """The four panels of the module docstring; the data: the study's summary (one row per policy and size)."""
    import pandas as pd

    df = pd.DataFrame(study.summary())
    fig = new_figure(11.0, 7.6)
    axes = fig.subplots(2, 2).ravel()
    seeds = len(study.seeds)
    for ax, (col, label) in zip(axes, PANELS):
        for i, (policy, g) in enumerate(df.groupby("batching", sort=False)):
            colour = SERIES_COLOURS[i % len(SERIES_COLOURS)]
            x = g["robots"].to_numpy()
            ax.plot(x, g[col], marker="o", color=colour, label=policy)
            if seeds > 1:
                ax.fill_between(x, g[f"{col}.p10"], g[f"{col}.p90"], color=colour, alpha=0.18, linewidth=0)
            if col == "T_halt_ms":
                ax.plot(x, g["worst.T_halt_ms"], linestyle=":", color=colour, alpha=0.8)
            closed = g[_CLOSED[col]] if col in _CLOSED else None
            if closed is not None and closed.notna().any():
                ax.plot(x, closed, linestyle="none", marker="x", markersize=8, color="black", alpha=0.7)
        if df["robots"].nunique() <= 16:
            ticks = sorted(df["robots"].unique())
            ax.set_xticks(ticks, [str(v) for v in ticks])
        ax.set_xlabel("robots on one server", fontsize=BASE_FONT + 1)
        ax.set_ylabel(label, fontsize=BASE_FONT + 1)
        ax.set_ylim(bottom=0, top=1.05 if col == "accelerator_utilisation" else None)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=BASE_FONT)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="outside lower center", ncols=min(5, len(labels)), fontsize=BASE_FONT, frameon=False
    )
    band = f"; bands: 10-90% of {seeds} seeds" if seeds > 1 else ""
    hz = study.settings.get("control_hz", math.nan)
    how = study.settings.get("batch_cost", "measured")
    cost = "" if how == "measured" else f", batches costed {how}"
    title = (
        f"{study.mix} on {study.profile} at {hz:g} Hz{cost}\nmeans over robots{band}; the worst robot's T_halt dotted"
    )
    fig.suptitle(title, fontsize=BASE_FONT + 2, fontweight="bold")
    return Chart(fig, df, title)
