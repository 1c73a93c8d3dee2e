"""Every command line a user might type ends in output or one line of error.

Hypothesis builds command lines from the real commands and options, with
values a user gets wrong: negative, huge and NaN numbers, unicode, unknown
names, fleet sizes, groups, batching policies, starts, targets and network
links past every rule, outputs in places that cannot be written, folders where a file is
expected, inputs that are not regular files (a FIFO, /dev/zero), a folder of
someone else's work as the report's folder, and the sizes past every limit
(an axis, the seeds, a sweep's runs and work, a chunk). Every run must exit 0
or 2, print no traceback, write one line of error when it fails, leave no
partial output file behind, and never touch a file vlatime did not write.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vlatime.cli.main import main
from vlatime.profile.schema import default_profile_path

SHIPPED = default_profile_path()

#: Values a user gets wrong, for any option.
BAD_NUMBERS = ["-1", "0", "nan", "inf", "-inf", "1e400", "99999999999999999999", "3.5", "ä", ""]
BAD_NAMES = ["nope", "ünïcode", "", "all,afm", "afm,"]
BAD_SETS = [
    "N_eo=99",
    "h=-1",
    "g=nan",
    "bogus=1",
    "h",
    "=",
    "eta=1e400",
    "p=ä",
    "d=auto",
    "saliency=/nonexistent.csv",
    "h=1000000000",
    "chunk=1000000000",
    "denoise_steps=100000000",
    "transport=1e308",
    "saliency=/dev/zero",
]
#: Axis values past the limits (`vlatime.sweep.grid`): counted, never built.
BAD_VARY = [
    "N_eo=5..1",
    "h=",
    "nope=1",
    "N_eo=ä",
    "=1",
    "N_eo=0..100000000",
    "N_eo=0..1000000000000000000000000000000",
    "h=1,1e999",
    "h=NaN",
    "h=1..1000:1000000000",
    "network=nope",
    "network=",
    "network=wifi6,wifi6",
    "network=/dev/zero.csv",
]
BAD_SCALE = [
    "observe=1e308",
    "observe=0",
    "observe=inf",
    "observe=-1",
    "observe=1e-300..1e300:3:log",
    "nope=1",
    "observe=0.5..2:100000000",
]
BAD_SEEDS = ["0", "1000000000", "0..1000000000", "-1", "3,3", "ä"]
#: `vlatime fleet`'s own values: sizes, groups, policies, starts, targets.
BAD_ROBOTS = ["0", "-1", "1..100000", "5..1", "1,1", "ä", "", "1.5", "99999999999999999999", "1..", ".."]
BAD_GROUPS = ["sync:0", "sync@0", "sync:99999", "afm:2@nan", ":3", "sync@", "sync:2:3", "afm+aeo:4,,sync", "ä:1"]
BAD_BATCHING = [
    "lifo",
    "static",
    "static:0:1",
    "static:2:-1",
    "static:2:nan",
    "static:2:1e400",
    "static:99999:1",
    "continuous:0",
    "continuous:1:2",
    "fifo:1",
    "fifo,fifo",
    ",",
    "",
    "continuous",
]
BAD_STAGGER = ["-1", "nan", "inf", "randomly", "", "1e308", "ä"]
BAD_ROBOT_CORES = ["0", "-1", "1.5", "x", "", "99999999999999999999999"]
BAD_TARGETS = ["T_halt_ms", "nope<=1", "T_halt_ms<=nan", "T_halt_ms<=", "", "ä<=1", "T_halt_ms<=1e400"]
#: `whatif --batch` sizes past their checks (`vlatime.whatif.batch.parse_sizes`).
BAD_BATCHES = ["0", "1,1", "4..1", "1..100000", "1,99999", "a", "", "2.5"]


def _networks(tmp: Path) -> list[str]:
    """`--network` values that cannot work: unknown names, missing or unreadable files, bad contents."""
    return [
        "nope",
        "",
        "ünïcode",
        str(tmp / "missing.csv"),
        str(tmp / "fifo.csv"),
        str(tmp / "dir.csv"),
        str(tmp / "bad.csv"),
        str(tmp / "bad.json"),
        str(tmp / "thesis" / "report.json"),
        "/dev/zero",
        "/proc/x.json",
    ]


def _paths(tmp: Path, suffix: str) -> list[str]:
    """Output paths that cannot work (a folder, /proc, no suffix, a FIFO, a device, someone's folder)
    and some that can."""
    return [
        str(tmp),
        f"/proc/vlatime{suffix}",
        str(tmp / "out"),
        str(tmp / "a" / "b" / f"c{suffix}"),
        str(tmp / f"ünï{suffix}"),
        str(tmp / "fifo"),
        "/dev/zero",
        str(tmp / "thesis"),
    ]


def _inputs(tmp: Path) -> list[str]:
    """Profile paths that cannot be read: missing, a folder, a FIFO (reading it would block), a device."""
    return [str(tmp / "missing.json"), str(tmp), str(tmp / "fifo"), "/dev/zero", str(tmp / "thesis" / "report.json")]


def _plant(tmp: Path) -> None:
    """What a user had there before: a FIFO, and another tool's report.json beside a thesis."""
    os.mkfifo(tmp / "fifo")
    os.mkfifo(tmp / "fifo.csv")
    (tmp / "dir.csv").mkdir()
    (tmp / "bad.csv").write_text("rtt_ms\n1\nx\n")
    (tmp / "bad.json").write_text('{"loss": 3}')
    (tmp / "lab.csv").write_text("rtt_ms\n8\n30\n")
    (tmp / "flaky.json").write_text('{"id": "flaky", "loss": 0.05, "reply_timeout_ms": 300}')
    (tmp / "thesis").mkdir()
    (tmp / "thesis" / "report.json").write_text('{"tool": "latexmk"}')
    (tmp / "thesis" / "thesis.tex").write_text("chapter 1")


def _untouched(tmp: Path) -> None:
    assert (tmp / "thesis" / "thesis.tex").read_text() == "chapter 1"
    assert (tmp / "thesis" / "report.json").read_text() == '{"tool": "latexmk"}'
    assert sorted(p.name for p in (tmp / "thesis").iterdir()) == ["report.json", "thesis.tex"]
    assert (tmp / "fifo").is_fifo()


def _valid(tmp: Path) -> dict[str, list[str]]:
    """One working command line per command (small runs, so a success costs little)."""
    return {
        "simulate": [
            "simulate",
            "-p",
            "afm+aeo",
            "-n",
            "40",
            "--seed",
            "1",
            "-f",
            "json",
            "--trace",
            str(tmp / "t.json"),
            "--profile",
            str(SHIPPED),
        ],
        "simulate-all": ["simulate", "-p", "all", "-n", "30", "-f", "csv", "--set", "h=5"],
        "sweep": ["sweep", "-p", "afm+neo", "--vary", "N_eo=0..2", "-n", "30", "--plot", str(tmp / "s.png")],
        "sweep-grid": [
            "sweep",
            "-p",
            "afm+neo",
            "--vary",
            "N_eo=0..1",
            "--scale",
            "observe=0.5,1",
            "--seeds",
            "2",
            "-n",
            "30",
            "--profile",
            str(SHIPPED),
        ],
        "plot": ["plot", "timeline", "-p", "sync", "--out", str(tmp / "t.png"), "--cycles", "2"],
        "report": ["report", "--pipelines", "afm", "-n", "30", "--out", str(tmp / "rep"), "--log-actions", "20"],
        "pipelines": ["pipelines", "-f", "json"],
        "whatif": ["whatif", "--device", "l4", "--model", "smolvla", "--out", str(tmp / "w.json")],
        "fleet": [
            "fleet",
            "-p",
            "afm+aeo:2,sync",
            "-r",
            "1..3",
            "-n",
            "40",
            "--seeds",
            "2",
            "--target",
            "T_halt_ms<=50",
            "--stagger",
            "5",
            "--control-hz",
            "20",
            "--robot-cores",
            "1",
            "--plot",
            str(tmp / "f.png"),
            "--out",
            str(tmp / "f.parquet"),
        ],
        "fleet-batching": [
            "fleet",
            "-p",
            "sync",
            "-r",
            "2",
            "-n",
            "40",
            "-b",
            "static:2:5",
            "--batch-cost",
            "flat",
            "--execute",
            "period",
            "--stagger",
            "random",
            "-f",
            "json",
            "--profile",
            str(SHIPPED),
        ],
        "whatif-batch": ["whatif", "--device", "l4", "--batch", "1,2,4", "-f", "json"],
        "simulate-network": ["simulate", "-p", "sync", "-n", "40", "--network", "wifi6", "-f", "json"],
        "simulate-trace": ["simulate", "-p", "afm", "-n", "40", "--network", str(tmp / "lab.csv")],
        "sweep-network": ["sweep", "-p", "sync", "--vary", "network=loopback,lte", "-n", "30"],
        "sweep-grid-network": ["sweep", "-p", "sync", "--vary", "h=2,5", "--network", "5g", "--seeds", "2", "-n", "30"],
        "whatif-fleet": [
            "whatif",
            "--device",
            "a800,orin-nano",
            "-p",
            "afm",
            "-n",
            "40",
            "--control-hz",
            "20",
            "--plot",
            str(tmp / "f.png"),
        ],
        "whatif-fleet-network": ["whatif", "--device", "a800,l4", "-p", "afm", "-n", "40", "--network", "5g"],
        "fleet-device": [
            "fleet",
            "-p",
            "afm",
            "-r",
            "1,2",
            "-n",
            "40",
            "--device",
            "a800,l4",
            "--target",
            "T_halt_ms<=400",
        ],  # fmt: skip
        "fleet-network": ["fleet", "-p", "afm+aeo:2,sync", "-r", "1..3", "-n", "30", "--network", "wifi6"],
        "fleet-network-trace": [
            "fleet",
            "-p",
            "sync",
            "-r",
            "2",
            "-n",
            "30",
            "--network",
            str(tmp / "lab.csv"),
            "-f",
            "json",
        ],
        "fleet-network-lossy": ["fleet", "-p", "sync", "-r", "2", "-n", "30", "--network", str(tmp / "flaky.json")],
    }


FLEET_BAD = {
    "-p": BAD_NAMES + BAD_GROUPS,
    "-r": BAD_ROBOTS,
    "-b": BAD_BATCHING,
    "--batch-cost": BAD_NAMES,
    "--execute": BAD_NAMES,
    "--stagger": BAD_STAGGER,
    "--target": BAD_TARGETS,
    "--robot-cores": BAD_ROBOT_CORES,
}
"""The values `vlatime fleet` gets wrong per option (the others: the shared ones below)."""


def _faults(argv: list[str], tmp: Path) -> list[list[str]]:
    """Command lines with one mistake each: every option value replaced by a bad one, or an option dropped."""
    out = []
    for i, a in enumerate(argv):
        if not a.startswith("-") or i + 1 >= len(argv) or argv[i + 1].startswith("-"):
            continue
        value = argv[i + 1]
        fleet = argv[0] == "fleet"
        if fleet and a in FLEET_BAD:
            bad = FLEET_BAD[a]
        elif a in ("--trace", "--plot", "--out"):
            suffix = Path(value).suffix
            bad = _paths(tmp, suffix) + [str(tmp / "x.txt")]
        elif a in ("-p", "--pipelines", "--device", "--model"):
            bad = BAD_NAMES
        elif a == "--set":
            bad = BAD_SETS
        elif a == "--vary":
            bad = BAD_VARY
        elif a == "--scale":
            bad = BAD_SCALE
        elif a == "--seeds":
            bad = BAD_SEEDS
        elif a == "--network":
            bad = _networks(tmp)
        elif a == "--batch" and argv[0] == "whatif":
            bad = BAD_BATCHES
        elif a == "--profile":
            bad = _inputs(tmp)
        else:
            bad = BAD_NUMBERS
        out += [argv[: i + 1] + [b] + argv[i + 2 :] for b in bad]
        out.append(argv[:i] + argv[i + 2 :])
    return out


@st.composite
def command_lines(draw, tmp: Path):
    argv = draw(st.sampled_from(sorted(_valid(tmp).items())))[1]
    if draw(st.integers(0, 9)) < 2:
        return argv  # a working command line, which must succeed
    return draw(st.sampled_from(_faults(argv, tmp) or [argv]))


def _run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    old = sys.argv
    sys.argv = ["vlatime", *argv]
    code = 0
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            main()
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    finally:
        sys.argv = old
    return code, err.getvalue()


def _no_partial_outputs(tmp: Path) -> None:
    for p in tmp.rglob("*"):
        assert not p.name.endswith((".tmp", ".probe")), f"left behind: {p}"
        if p.is_file() and p.suffix == ".json":
            json.loads(p.read_text(encoding="utf-8"))
        if p.is_file() and p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.data())
def test_every_command_line_ends_in_output_or_one_line_of_error(data):
    tmp = Path(tempfile.mkdtemp(prefix="vlatime-fuzz-"))
    here = os.getcwd()
    # A dropped --out falls back to a default path under the working directory: keep it in tmp.
    os.chdir(tmp)
    try:
        _plant(tmp)
        argv = data.draw(command_lines(tmp))
        code, err = _run(argv)
        assert code in (0, 2), (argv, code, err)
        assert "Traceback" not in err, (argv, err)
        if code == 2:
            lines = [ln for ln in err.splitlines() if ln.strip()]
            assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)
        _no_partial_outputs(tmp)
        _untouched(tmp)
    finally:
        os.chdir(here)
        shutil.rmtree(tmp, ignore_errors=True)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["simulate", "-p", "afm", "--trace", "/proc/x.json"], "cannot write /proc/x.json"),
        (["simulate", "-p", "afm", "--seed", "-1"], "seed"),
        (["plot", "timeline", "-p", "afm", "--out", "/proc/t.png"], "cannot write /proc/t.png"),
        (["simulate", "-p", "afm", "--actions", "99999999999999999999"], "at most"),
        (["sweep", "-p", "sync", "--scale", "observe=1e308"], "too large to simulate"),
        (["sweep", "-p", "sync", "--vary", "N_eo=0..1000000000000000000000000000000"], "more than the 1,000,000"),
        (["sweep", "-p", "afm+neo", "--vary", "N_eo=0..100000000"], "more than the 1,000,000 an axis takes"),
        (["sweep", "-p", "afm+neo", "--vary", "N_eo=0,1", "--seeds", "1000000000"], "seeds a sweep takes"),
        (["sweep", "-p", "afm+neo", "--set", "h=1000000000", "--vary", "N_eo=0,1"], "less than or equal to 10000"),
        (
            ["sweep", "-p", "afm+neo", "--vary", "N_eo=0..999", "--vary", "h=1..1000", "--seeds", "2"],
            "2,000,000 runs, more than the 1,000,000 a sweep holds",
        ),
        (["sweep", "-p", "afm", "--vary", "h=1..1000", "--seeds", "100", "-n", "200000"], "more than the 1e+10"),
        (["whatif", "--device", "a800,h100", "-p", "all", "-n", "100000000"], "at most 20,000,000"),
        (["whatif", "--device", "a800", "-p", "afm", "-n", "0"], "actions must be a whole number >= 1"),
        (["simulate", "-p", "afm", "--profile", "/dev/zero"], "it is a character device, not a regular file"),
        (["validate", "--seeds", "0"], "--seeds must be a whole number from 1 to 1000"),
        (["validate", "--client-cores", "-1"], "--client-cores: -1 is not a core"),
        (["fleet", "-p", "sync", "-r", "1..2000"], "from 1 to 1024"),
        (["fleet", "-p", "sync", "-r", "99999999999999999999"], "from 1 to 1024"),
        (["fleet", "-p", "sync", "-b", "static:2:1e400"], "the timeout must be from 0"),
        (["fleet", "-p", "sync", "-r", "1..1000", "-n", "20000000"], "more than the 1e+10"),
        (["fleet", "-p", "sync", "-r", "1000", "-n", "100000"], "more than a run can hold"),
        (["fleet", "-p", "sync", "--network", "5g", "--set", "transport=2"], "both set the transport"),
    ],
)
def test_the_inputs_that_once_crashed(argv, needle):
    code, err = _run(argv)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_every_network_and_batch_mistake_is_one_line_and_touches_nothing():
    # Every fault of the options this feature added, not a sample: each must end in one line of error.
    tmp = Path(tempfile.mkdtemp(prefix="vlatime-fuzz-net-"))
    here = os.getcwd()
    os.chdir(tmp)
    try:
        _plant(tmp)
        lines = [v for k, v in _valid(tmp).items() if "network" in k or k == "whatif-batch"]
        faults = [f for argv in lines for f in _faults(argv, tmp) if _touches_new_option(argv, f)]
        assert len(faults) > 40
        for argv in faults:
            code, err = _run(argv)
            assert code in (0, 2) and "Traceback" not in err, (argv, err)
            if code == 2:
                assert len([ln for ln in err.splitlines() if ln.strip()]) == 1, (argv, err)
        _no_partial_outputs(tmp)
        _untouched(tmp)
    finally:
        os.chdir(here)
        shutil.rmtree(tmp, ignore_errors=True)


def _touches_new_option(argv: list[str], fault: list[str]) -> bool:
    """Whether `fault` (one mistake in `argv`) changed or dropped `--network`, `--batch` or a network axis."""

    def new(args: list[str]) -> list[tuple[str, str]]:
        return [(a, b) for a, b in zip(args, args[1:]) if a in ("--network", "--batch") or b.startswith("network=")]

    return new(argv) != new(fault) and len(fault) >= len(argv) - 2


def _fleet_run_faults(tmp: Path) -> list[list[str]]:
    """One mistake each in the options of the real fleet runs: `profile --batch`, `serve --batching`,
    `validate --robots/--batching/--network`. None may start a model, a server or a client."""
    prof = ["profile", "--model", "pi05", "--preset", "tiny", "--out", str(tmp / "p.json")]
    serve = ["serve", "--model", "pi05", "--preset", "tiny", "--port", "0"]
    val = ["validate", "-p", "sync", "--preset", "tiny", "--out", str(tmp / "fv"), "-n", "10"]
    bad_batching = [b for b in BAD_BATCHING if b != "continuous"]  # a fleet needs curves for it; a server does not
    return (
        [prof + ["--batch", b] for b in BAD_BATCHES]
        + [prof + ["--describe", "--batch", "2"], ["profile", "--server", "ws://127.0.0.1:9", "--batch", "2"]]
        + [serve + ["--batching", b] for b in bad_batching]
        + [val + ["--robots", r] for r in BAD_ROBOTS]
        + [val + ["--robots", "2", "--batching", b] for b in bad_batching]
        + [val + ["--robots", "2", "--network", n] for n in _networks(tmp)]
        + [val + ["--robots", "2", "-n", n] for n in BAD_NUMBERS]
        + [
            val + ["--batching", "continuous"],
            val + ["--network", "wifi6"],
            val + ["--robots", "2", "--fault", "drop-reply@3"],
        ]
        + [["validate", "--robots", "2", "--out", str(tmp / "fv")], val[:1] + ["-p", "nope", "--robots", "2"]]
    )


def test_every_fleet_run_mistake_is_one_line_and_starts_nothing():
    tmp = Path(tempfile.mkdtemp(prefix="vlatime-fuzz-fleetrun-"))
    here = os.getcwd()
    os.chdir(tmp)
    try:
        _plant(tmp)
        faults = _fleet_run_faults(tmp)
        assert len(faults) > 60
        for argv in faults:
            code, err = _run(argv)
            lines = [ln for ln in err.splitlines() if ln.strip()]
            assert code == 2 and "Traceback" not in err, (argv, code, err)
            assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)
            assert not (tmp / "p.json").exists() and not (tmp / "fv").exists(), argv
        _no_partial_outputs(tmp)
        _untouched(tmp)
    finally:
        os.chdir(here)
        shutil.rmtree(tmp, ignore_errors=True)
