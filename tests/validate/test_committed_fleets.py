"""The committed fleet validations (reports/fleet/): every robot's log is there, compressed and
readable, each robot's measured numbers in fidelity.csv come from its log, and the manifest lists
every file as it is."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from vlatime.manifest import VALIDATION, check_replaceable
from vlatime.runtime import logs
from vlatime.runtime.convert import to_run
from vlatime.simulate.run import slug

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = sorted(p for p in (ROOT / "reports" / "fleet").iterdir() if p.is_dir())


def _rows(folder: Path) -> list[dict]:
    with open(folder / "fidelity.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _log(folder: Path, row: dict) -> Path:
    """The robot's client log: runs/<pipeline>/<batching>/x<N>/robot-<i>/client.jsonl.gz."""
    n = int(row["robots"])
    name = row["fleet"].split(f", {row['batching']}, {n} robot")[0]
    return folder / "runs" / slug(name) / slug(row["batching"]) / f"x{n}" / f"robot-{row['robot']}" / "client.jsonl.gz"


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda p: p.name)
def test_every_robots_measured_numbers_come_from_its_log(folder):
    rows = [r for r in _rows(folder) if r["robot"] not in ("", "fleet") and r["metric"] == "T_action_ms"]
    assert rows
    for r in rows:
        records = list(logs.read(_log(folder, r)))
        assert records[0]["kind"] == "header"
        assert to_run(records).metrics().T_action_ms == pytest.approx(float(r["measured"]), rel=1e-9)


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda p: p.name)
def test_each_fleet_has_its_robots_and_the_manifest_lists_every_file(folder):
    sizes = {(r["fleet"], int(r["robots"])) for r in _rows(folder)}
    for fleet, n in sizes:
        robots = {r["robot"] for r in _rows(folder) if r["fleet"] == fleet and r["robot"] not in ("", "fleet")}
        assert robots == {str(i) for i in range(n)}
    for server in folder.glob("runs/*/server.jsonl.gz"):
        assert next(iter(logs.read(server)))["kind"] == "header"
    check_replaceable(folder, VALIDATION)
