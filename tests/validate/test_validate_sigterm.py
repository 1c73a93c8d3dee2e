"""SIGTERM to `vlatime validate` stops the server and the robot client it
started, as Ctrl-C does; and a rerun reuses a run only if its spec is the same.

The real `validate()` and its handler run in a child process; only the
processes it starts are stand-ins (a /healthz server and a client that never
finishes), so that no model loads.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vlatime.errors import VlatimeError

ROOT = Path(__file__).resolve().parents[2]

_SERVER = r"""
import http.server, os, sys
open(sys.argv[2], "w").write(str(os.getpid()))
class H(http.server.BaseHTTPRequestHandler):
    def do_GET(self):
        self.send_response(200); self.end_headers()
    def log_message(self, *a):
        pass
http.server.HTTPServer(("127.0.0.1", int(sys.argv[1])), H).serve_forever()
"""

_CLIENT = r"""
import os, signal, sys
open(sys.argv[1], "w").write(str(os.getpid()))
signal.pause()  # a run that has not finished when validate is stopped
"""

_VALIDATE = r"""
import sys
from pathlib import Path
import vlatime.validate.run as run
from vlatime.profile.schema import default_profile_path
fake = Path(sys.argv[1])
run.inputs.check_installed = lambda: None
run.model_chunk = lambda server: 10
run.serve_command = lambda model, preset, port, **kw: [sys.executable, str(fake / "server.py"), str(port),
                                                       str(fake / "server.pid")]
run.supervise.CLIENT = [sys.executable, str(fake / "client.py"), str(fake / "client.pid")]
sys.argv = ["vlatime", "validate", "-p", "sync", "--preset", "tiny", "-n", "5", "--seeds", "1",
            "--server-cores", "", "--client-cores", "", "--profile", str(default_profile_path()),
            "--out", str(fake / "out")]
from vlatime.cli.main import main
main()
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")  # a zombie has exited; only its parent's wait is missing


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_sigterm_stops_the_server_and_the_client(tmp_path):
    (tmp_path / "server.py").write_text(_SERVER)
    (tmp_path / "client.py").write_text(_CLIENT)
    proc = subprocess.Popen(
        [sys.executable, "-c", _VALIDATE, str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    pids: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while not (tmp_path / "client.pid").exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)  # polling for the client's pid file: it is running once that is there
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)  # the pid is written first thing: give the write a moment to be whole
        pids = [int((tmp_path / f).read_text()) for f in ("server.pid", "client.pid")]
        assert all(_alive(p) for p in pids)
        proc.send_signal(signal.SIGTERM)  # validate alone, not its process group
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 143, err
        assert err.strip().splitlines()[-1] == "error: terminated", err
        deadline = time.monotonic() + 10
        while any(_alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [p for p in pids if _alive(p)], "validate left its server or client running"
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in pids:
            if _alive(p):
                os.kill(p, signal.SIGKILL)


class _Server:
    uri = "ws://127.0.0.1:1"


def _args(**changes) -> dict:
    args = dict(
        actions=5,
        execute="measured",
        faults=(),
        client_cores=[0],
        seeds=1,
        seed=0,
        timeout_s=10.0,
        reply_timeout_ms=1000.0,
        model="pi05",
        preset="tiny",
        server_cores=[1],
    )
    return {**args, **changes}


def test_a_rerun_reuses_a_run_only_with_the_same_spec(tmp_path, monkeypatch):
    import vlatime.validate.run as run
    from vlatime.profile.schema import default_profile_path

    ran: list[dict] = []

    def fake_client(spec, folder, cores, timeout_s):
        ran.append(spec.model_dump())
        Path(spec.result).write_text("{}")
        Path(spec.log).write_text("")
        return None

    monkeypatch.setattr(run.supervise, "run_client", fake_client)
    monkeypatch.setattr(run, "check_pipeline", lambda *a, **k: "checked")
    prof = tmp_path / "profile.json"
    prof.write_bytes(default_profile_path().read_bytes())

    def one(params=None, **changes):
        return run._one("sync", "sync", params or {"h": 5}, _Server(), prof, tmp_path, _args(**changes), None)

    assert one() == ("checked", None) and len(ran) == 1
    one()
    assert len(ran) == 1  # the same spec: the finished run is reused
    for changes in (
        {"actions": 6},
        {"faults": ("drop-reply@3",)},
        {"client_cores": [1]},
        {"server_cores": [0]},
        {"execute": "period"},
        {"model": "smolvla"},
        {"preset": "small"},
        {"seed": 1},
    ):
        n = len(ran)
        one(**changes)
        assert len(ran) == n + 1, changes  # a different spec: run again
        one(**changes)
        assert len(ran) == n + 1, changes
    n = len(ran)
    one(params={"h": 4})
    assert len(ran) == n + 1
    prof.write_text(prof.read_text().replace('"name"', '"description": "edited", "name"', 1))
    one(params={"h": 4})
    assert len(ran) == n + 2  # the same path, another profile


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"seeds": 0}, "--seeds must be a whole number from 1 to 1000, got 0"),
        ({"seeds": 10**6}, "--seeds must be a whole number from 1 to 1000"),
        ({"client_cores": [-1]}, "--client-cores: -1 is not a core this process may run on"),
        ({"server_cores": [10**30]}, "--server-cores: 1000000000000000000000000000000 is not a core"),
    ],
)
def test_bad_counts_are_refused_before_anything_starts(tmp_path, kwargs, words):
    from vlatime.validate.run import validate

    with pytest.raises(VlatimeError, match=words):
        validate("sync", "pi05", "tiny", actions=5, out=str(tmp_path / "v"), **kwargs)
    assert not (tmp_path / "v").exists()


def test_validate_writes_only_into_its_own_folder(tmp_path):
    from vlatime.validate.run import validate

    (tmp_path / "thesis.tex").write_text("chapter 1")
    with pytest.raises(VlatimeError, match="refusing to write into .*vlatime did not write it"):
        validate("sync", "pi05", "tiny", actions=5, out=str(tmp_path), client_cores=[], server_cores=[])
    assert [p.name for p in tmp_path.iterdir()] == ["thesis.tex"]
