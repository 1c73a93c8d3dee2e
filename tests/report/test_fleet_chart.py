"""The fleet chart: four panels against robots, a line per policy, bands across seeds, the closed form marked."""

from __future__ import annotations

import pytest

from vlatime.fleet import fleet
from vlatime.report.plots.fleet import PANELS, fleet_chart


@pytest.fixture(scope="module")
def study():
    return fleet("sync", robots="1..3", actions=150, batching=["fifo", "continuous"], batch_cost="flat", seeds=2)


def test_four_panels_a_line_per_policy(study):
    chart = fleet_chart(study)
    axes = chart.figure.axes
    assert len(axes) == 4
    assert [ax.get_ylabel() for ax in axes] == [label for _, label in PANELS]
    labels = [ln.get_label() for ln in axes[0].get_lines() if not ln.get_label().startswith("_")]
    assert labels == ["fifo", "continuous"]


def test_seeds_draw_bands(study):
    chart = fleet_chart(study)
    assert len(chart.figure.axes[0].collections) == 2  # a 10-90% band per policy


def test_its_data_is_the_summary(study):
    df = fleet_chart(study).to_dataframe()
    assert list(df["robots"]) == [1, 2, 3, 1, 2, 3] and "T_halt_ms.p90" in df


def test_the_closed_form_is_marked_where_it_covers_a_point():
    s = fleet("sync", robots="1,2", actions=150, deterministic=True, stagger=238.0)
    ax = fleet_chart(s).figure.axes[0]
    marks = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert marks and list(marks[0].get_ydata()) == pytest.approx([74.6, 95.2])


def test_it_saves(study, tmp_path):
    path = fleet_chart(study).save(tmp_path / "f.svg")
    assert path.read_text().lstrip().startswith("<?xml")
