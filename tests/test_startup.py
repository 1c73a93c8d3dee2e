"""The CLI's start-up loads no heavy library it does not use.

Each check runs in a fresh interpreter (this test process has long since
imported pandas and more) and reads `sys.modules` there. Timings are measured
by benchmarks/startup.py, never asserted here.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT

#: Libraries no start-up path may import. rich.table renders tables only; rich
#: as a whole stays out too, since plain click help needs none of it.
HEAVY = ("pandas", "matplotlib", "pyarrow", "dask", "distributed", "torch", "transformers", "rich")

_PROBE = """
import contextlib, io, json, sys
argv = json.loads(sys.argv[1])
if argv is None:
    import vlatime.cli.main
else:
    sys.argv = ["vlatime", *argv]
    from vlatime.cli.main import main
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            main()
    except SystemExit as e:
        assert not e.code, (e.code, out.getvalue())
    assert out.getvalue(), "the command printed nothing"
print(json.dumps(sorted(sys.modules)))
"""


def _modules_after(argv) -> set[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(argv)], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    return set(json.loads(proc.stdout.splitlines()[-1]))


def _heavy(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if m.split(".")[0] in HEAVY)


@pytest.mark.parametrize(
    "argv",
    [
        None,  # `import vlatime.cli.main`: what every command pays
        ["--help"],
        ["simulate", "--pipeline", "afm", "--actions", "300", "--format", "json"],
        ["simulate", "--pipeline", "sync", "--actions", "300", "--format", "json", "--deterministic"],
        ["simulate", "--pipeline", "afm", "--actions", "300", "--format", "json", "--network", "wifi6"],
        ["fleet", "--pipeline", "afm+aeo:2,sync", "--robots", "1..3", "--actions", "100", "--format", "json"],
    ],
    ids=["import", "help", "simulate-json", "simulate-sync-json", "simulate-network-json", "fleet-json"],
)
def test_start_up_loads_no_heavy_library(argv):
    mods = _modules_after(argv)
    assert "vlatime.cli.main" in mods  # the probe did import the CLI
    assert _heavy(mods) == []


def test_one_pipeline_loads_one_pipeline_module():
    mods = _modules_after(["simulate", "--pipeline", "afm", "--actions", "300", "--format", "json"])
    loaded = {m.rsplit(".", 1)[1] for m in mods if m.startswith("vlatime.simulate.pipelines.")}
    # The shared parts (base, chunk and kernels, which the vector engine reads) are not pipelines.
    from vlatime.simulate.pipelines import SHARED

    assert loaded - set(SHARED) == {"afm"}


def test_the_probe_sees_heavy_imports():
    # the check above can fail: a table rendering does load rich, a sweep table pandas
    mods = _modules_after(["simulate", "--pipeline", "afm", "--actions", "300"])
    assert "rich.table" in mods
    mods = _modules_after(["sweep", "-p", "afm+neo", "--vary", "N_eo=0,1", "--actions", "300", "-f", "json"])
    assert "pandas" in mods
