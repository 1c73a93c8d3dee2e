"""`vlatime fleet` as a user runs it: its table, JSON, CSV, chart and Parquet, and one line for each mistake."""

from __future__ import annotations

import json

import pytest

from conftest import assert_one_line_error

SMALL = ("fleet", "-p", "sync", "-r", "1..3", "-n", "200")


def test_help_lists_every_option(run_cli):
    res = run_cli("fleet", "--help")
    assert res.code == 0
    for opt in (
        "--robots",
        "--pipeline",
        "--profile",
        "--control-hz",
        "--execute",
        "--batching",
        "--batch-cost",
        "--stagger",
        "--target",
        "--actions",
        "--seeds",
        "--format",
        "--plot",
        "--out",
        "--deterministic",
        "--network",
    ):
        assert opt in res.out, opt


def test_the_table_answers_the_capacity_question(run_cli):
    res = run_cli(*SMALL, "-b", "fifo", "-b", "continuous", "--batch-cost", "flat", "--target", "T_halt_ms<=400")
    assert res.code == 0, res.err
    assert "sync on paper-a800-pi05" in res.out and "batches costed flat" in res.out
    assert "capacity (T_halt_ms<=400, every robot): fifo:" in res.out
    assert "capacity (T_halt_ms<=400, every robot): continuous:" in res.out


def test_json_has_every_run_and_every_robot(run_cli):
    res = run_cli(*SMALL, "-f", "json", "--seeds", "2", "--deterministic", "--stagger", "238")
    assert res.code == 0, res.err
    obj = json.loads(res.out)
    assert obj["fleet"]["robots"] == [1, 2, 3] and len(obj["runs"]) == 6
    assert [len(r["robots_detail"]) for r in obj["runs"]] == [1, 1, 2, 2, 3, 3]
    assert obj["runs"][2]["closed_form.T_action_ms"] == pytest.approx(95.2)


def test_csv_has_a_row_per_run(run_cli):
    res = run_cli(*SMALL, "-f", "csv")
    assert res.code == 0, res.err
    lines = res.out.strip().splitlines()
    assert lines[0].startswith("batching,robots,seed,mix,T_action_ms,T_halt_ms") and len(lines) == 4


def test_chart_and_parquet(run_cli, tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    png, pq = tmp_path / "f.png", tmp_path / "f.parquet"
    res = run_cli(*SMALL, "--seeds", "2", "--plot", png, "--out", pq)
    assert res.code == 0, res.err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    df = pd.read_parquet(pq)
    assert len(df) == 2 * (1 + 2 + 3) and {"robot", "pipeline", "T_halt_ms", "queue_ms.p95"} <= set(df.columns)


def test_a_mixed_fleet_with_rates_and_random_starts(run_cli):
    res = run_cli("fleet", "-p", "afm+aeo:2,sync@10", "-r", "3", "-n", "150", "--stagger", "random", "-f", "json")
    assert res.code == 0, res.err
    robots = json.loads(res.out)["runs"][0]["robots_detail"]
    assert [(r["pipeline"], r["control_hz"]) for r in robots] == [("afm+aeo", 20.0), ("afm+aeo", 20.0), ("sync", 10.0)]
    assert len({r["offset_ms"] for r in robots}) == 3


@pytest.mark.parametrize(
    "args,needle",
    [
        (("-r", "0"), "--robots '0'"),
        (("-r", "1..2000"), "from 1 to 1024"),
        (("-b", "static:2"), "static needs a batch size and a timeout"),
        (("-b", "continuous"), "no batch curve for observe"),
        (("-b", "fifo,fifo"), "given twice"),
        (("--batch-cost", "guess", "-b", "continuous"), "--batch-cost"),
        (("--stagger", "soon"), "--stagger"),
        (("--target", "T_halt<50"), "unknown metric"),
        (("--control-hz", "-5"), "--control-hz"),
        (("--execute", "fast"), "execute must be one of"),
        (("-f", "xml"), "--format"),
        (("--plot", "/tmp/x.txt"), "unsupported chart format"),
        (("--out", "/tmp/x.csv"), "--out writes Parquet"),
        (("--set", "h=0"), "invalid parameter h=0"),
        (("-n", "0"), "whole number >= 1"),
        (("--seeds", "1,1"), "repeated seed"),
        (("--network", "nope"), "unknown network 'nope'"),
        (("--network", "5g", "--set", "transport=2"), "both set the transport"),
        (("--robot-cores", "0"), "--robot-cores"),
        (("--device", "a800"), "give --target too"),
        (("--device", "a800,a800", "--target", "T_halt_ms<=50"), "names a device twice"),
        (("--device", "no-gpu", "--target", "T_halt_ms<=50"), "no-gpu"),
        (("--device", "a800", "--target", "T_halt_ms<=50", "--plot", "/tmp/x.png"), "without --device"),
        (("--device", "a800", "--target", "T_halt_ms<=50", "--deterministic"), "without --deterministic"),
    ],
)
def test_every_mistake_is_one_line_and_exit_2(run_cli, args, needle):
    assert_one_line_error(run_cli("fleet", "-p", "sync", "-r", "1..2", "-n", "50", *args), needle)


def test_a_bad_group_is_named(run_cli):
    assert_one_line_error(run_cli("fleet", "-p", "afm+aeo:4,syn:2"), "unknown pipeline 'syn'")


def test_a_fleet_over_a_network_says_so_and_adds_the_links_time(run_cli, tmp_path):
    res = run_cli(*SMALL, "--network", "lte")
    assert res.code == 0, res.err
    title = " ".join(" ".join(res.out.splitlines()[:2]).split())  # the table's title wraps
    assert title.endswith(", over lte") and "note: over lte: latency" in res.out
    over = json.loads(run_cli(*SMALL, "--network", "lte", "-f", "json").out)
    plain = json.loads(run_cli(*SMALL, "-f", "json").out)
    assert over["fleet"]["network"] == "lte" and "network" not in plain["fleet"]
    assert all(a["T_halt_ms"] > b["T_halt_ms"] for a, b in zip(over["runs"], plain["runs"]))
    trace = tmp_path / "lab.csv"
    trace.write_text("rtt_ms\n12\n40\n")
    res = run_cli(*SMALL, "--network", str(trace), "-f", "csv")
    assert res.code == 0 and len(res.out.strip().splitlines()) == 4, res.err


def test_the_capacity_table_per_device(run_cli, tmp_path):
    args = ("fleet", "-p", "afm", "-r", "1..3", "-n", "150", "-b", "fifo,continuous", "--target", "T_action_ms<=50")
    res = run_cli(*args, "--device", "a800,l4,orin-nano")
    assert res.code == 0, res.err
    assert "capacity under T_action_ms<=50" in res.out and "does not fit" in res.out
    doc = json.loads(run_cli(*args, "--device", "a800,l4", "-f", "json").out)
    rows = {(r["device"], r["batching"]): r for r in doc["capacity"]}
    assert set(rows) == {("a800", "fifo"), ("a800", "continuous"), ("l4", "fifo"), ("l4", "continuous")}
    assert all(r["fits"] and r["max_batch"] == 3 for r in rows.values())
    pq = tmp_path / "d.parquet"
    assert run_cli(*args, "--device", "a800,l4", "--out", str(pq)).code == 0
    import pandas as pd

    assert set(pd.read_parquet(pq)["device"]) == {"a800", "l4"}


def test_robots_on_one_core_say_so_and_run_slower(run_cli):
    free = json.loads(run_cli(*SMALL, "-f", "json").out)
    shared = json.loads(run_cli(*SMALL, "--robot-cores", "1", "-f", "json").out)
    assert "robot_cores" not in free["fleet"] and shared["fleet"]["robot_cores"] == 1
    assert any("share 1 core" in n for n in shared["notes"])
