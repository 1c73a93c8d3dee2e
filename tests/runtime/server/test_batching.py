"""`vlatime serve --batching` reads the fleet simulator's syntax, with its bounds and messages."""

from __future__ import annotations

import pytest

from vlatime.errors import VlatimeError
from vlatime.runtime.server import batching

VALUES = [
    "fifo",
    "static:4:10",
    "static:1:0",
    "static:4096:3600000",
    "continuous",
    "continuous:2",
    " continuous:8 ",
    "lifo",
    "static",
    "static:0:1",
    "static:2:-1",
    "static:2:nan",
    "static:2:inf",
    "static:2:1e400",
    "static:99999:1",
    "static:a:1",
    "static:2:x",
    "continuous:0",
    "continuous:1:2",
    "continuous:a",
    "fifo:1",
    "fifo,fifo",
    "",
    "ä",
]


@pytest.mark.parametrize("value", VALUES)
def test_the_server_reads_every_value_as_the_fleet_simulator_does(value):
    from vlatime.fleet.schedulers import parse_batching

    try:
        fleet = parse_batching(value)
    except VlatimeError as e:
        with pytest.raises(VlatimeError) as mine:
            batching.parse(value)
        assert str(mine.value) == str(e)
        return
    mine = batching.parse(value)
    assert (mine.policy, mine.size, mine.timeout_ms, mine.label) == (
        fleet.policy,
        fleet.size,
        fleet.timeout_ms,
        fleet.label,
    )


def test_the_bounds_are_the_profiles_and_the_fleets():
    from vlatime.fleet.schedulers import MAX_TIMEOUT_MS
    from vlatime.profile.batch import MAX_BATCH

    assert batching.MAX_BATCH == MAX_BATCH and batching.MAX_TIMEOUT_MS == MAX_TIMEOUT_MS


def test_checking_the_option_loads_no_blas_library():
    # `vlatime serve` checks --batching before it pins the process: numpy must not be loaded yet.
    import os
    import subprocess
    import sys

    from conftest import ROOT

    code = (
        "import sys\n"
        "from vlatime.runtime.server.serve import config\n"
        "cfg = config('pi05', 'tiny', 0, threads=1, batching='static:2:5')\n"
        "print(cfg.batching.label, [m for m in ('numpy', 'torch') if m in sys.modules])"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["static:2:5", "[]"]
