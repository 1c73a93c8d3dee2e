"""The policy server as a supervised process: started pinned, ready when its
`/healthz` answers 200 (never a sleep), restarted if it dies during a run
(the `server-restart` fault kills it on purpose), stopped at the end.

`vlatime serve` only listens after building and warming up its model, so a
refused connection means "not yet" and a 200 means "ready"; `wait_ready`
polls until one or the other is final (the server process died, or the time
ran out). It is the one health check of a server process (`ServerProcess`
and the tests use it). The profiler a validation runs first (`measure_profile`)
is started here too, pinned as the server will be.
"""

from __future__ import annotations

import http.client
import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Optional, Sequence

from vlatime import entry
from vlatime.atomic import write_text
from vlatime.errors import Terminated, VlatimeError
from vlatime.runtime.threads import THREAD_VARS
from vlatime.transport.loopback import free_port

#: The robot client's command line, before its spec file.
CLIENT = [sys.executable, "-m", "vlatime.runtime.client.client"]

__all__ = [
    "ServerProcess",
    "free_port",
    "healthz",
    "measure_profile",
    "pinned",
    "run_client",
    "run_clients",
    "serve_command",
    "stop_on_sigterm",
    "wait_ready",
]


def healthz(host: str, port: int, timeout_s: float = 2.0) -> bool:
    """Whether GET /healthz answers 200 now (False if nothing listens)."""
    conn = http.client.HTTPConnection(host, port, timeout=timeout_s)
    try:
        conn.request("GET", "/healthz")
        return conn.getresponse().status == 200
    except OSError:
        return False
    finally:
        conn.close()


def _last_line(path: Optional[Path]) -> str:
    if path is None or not path.is_file():
        return ""
    tail = path.read_text(errors="replace").strip().splitlines()[-1:] or ["(no output)"]
    return f": {tail[0][:300]}"


def wait_ready(
    host: str, port: int, timeout_s: float = 120.0, proc=None, poll_s: float = 0.05, stderr_path: Optional[Path] = None
) -> float:
    """Poll /healthz until it answers 200; returns the seconds waited.

    `proc` (a `subprocess.Popen`) is the server process: if it exits first,
    waiting stops at once with its exit code (and the last line of
    `stderr_path`, where it writes) in the error.
    """
    t0 = time.monotonic()
    while True:
        if healthz(host, port):
            return time.monotonic() - t0
        code = proc.poll() if proc is not None else None
        if code is not None:
            raise VlatimeError(
                f"the policy server on {host}:{port} exited with code {code} before it was ready"
                f"{_last_line(stderr_path)}"
            )
        if time.monotonic() - t0 > timeout_s:
            raise VlatimeError(f"the policy server on {host}:{port} was not ready after {timeout_s:.0f} s")
        time.sleep(poll_s)  # polling /healthz: the server says when it is ready


def serve_command(
    model: str,
    preset: str,
    port: int,
    host: str = "127.0.0.1",
    cores: Optional[Sequence[int]] = None,
    threads: int = 1,
    log: Optional[str] = None,
    device: str = "cpu",
    dtype: str = "auto",
    batching: str = "fifo",
) -> list[str]:
    """The command line of a policy server for a validation run: `vlatime serve`'s
    library call in a process of its own (`python -m vlatime.runtime.server`)."""
    kwargs = dict(model=model, preset=preset, port=port, host=host, threads=threads, device=device, dtype=dtype)
    if batching != "fifo":
        kwargs["batching"] = batching
    if cores:
        kwargs["cores"] = ",".join(map(str, cores))
    if log:
        kwargs["log"] = str(log)
    return [sys.executable, "-m", "vlatime.runtime.server", *entry.argv(**kwargs)]


def pinned(cores: Optional[Sequence[int]]):
    """A `preexec_fn` that pins a child process to `cores` (None: no pinning)."""
    if not cores or not hasattr(os, "sched_setaffinity"):
        return None
    return lambda: os.sched_setaffinity(0, list(cores))


def measure_profile(
    model: str,
    preset: str,
    path: Path,
    cores: Optional[Sequence[int]],
    samples: int = 20,
    dtype: str = "auto",
    batch: Sequence[int] = (),
) -> Path:
    """The profiler (`python -m vlatime.profile`) in a process pinned as the server will be, one torch thread;
    with `batch`, each model stage's batch curve at those sizes too."""
    extra = {"batch": ",".join(map(str, batch))} if batch else {}
    # Fixed camera frames, as the runtime's client sends: rendering would put ~140 ms of software
    # GL per camera into observe, which the client does not do.
    cmd = [
        sys.executable,
        "-m",
        "vlatime.profile",
        *entry.argv(
            model=model,
            preset=preset,
            env="lift",
            cameras="fixed",
            threads=1,
            samples=samples,
            dtype=dtype,
            out=str(path),
            **extra,
        ),
    ]
    env = dict(os.environ, **dict.fromkeys(THREAD_VARS, "1"))
    res = subprocess.run(cmd, preexec_fn=pinned(cores), env=env, capture_output=True, text=True)
    if res.returncode != 0:
        tail = (res.stderr.strip().splitlines() or ["(no output)"])[-1].removeprefix("error: ")
        raise VlatimeError(f"measuring the profile failed: {tail[:300]}")
    return path


def run_client(spec, folder: Path, cores, timeout_s: float) -> Optional[str]:
    """Run one robot client process (`ClientSpec` `spec`, written to `folder`) pinned to
    `cores`; returns None, or why it failed."""
    spec_path = folder / "spec.json"
    write_text(spec_path, spec.model_dump_json(indent=2))
    # One BLAS/OpenMP thread, as the profile timed execute (the client sets them too, for a
    # process started by hand); unset, numpy's and mujoco's pools start a thread per core.
    env = dict(os.environ, **dict.fromkeys(THREAD_VARS, "1"))
    try:
        res = subprocess.run(
            [*CLIENT, str(spec_path)],
            preexec_fn=pinned(cores),
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
    except subprocess.TimeoutExpired:
        return f"the run did not finish within {timeout_s:.0f} s"
    if res.returncode != 0:
        lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip() and "WARNING" not in ln]
        return (lines[-1] if lines else f"exit code {res.returncode}")[:400]
    return None


def _client_failure(proc: subprocess.Popen, err_path: Path) -> str:
    lines = [ln for ln in err_path.read_text(errors="replace").splitlines() if ln.strip() and "WARNING" not in ln]
    return (lines[-1] if lines else f"exit code {proc.returncode}")[:400]


def _ready(proc: subprocess.Popen) -> threading.Event:
    """Set once the client prints `ready` (or its output ends); its output is read to the end, so
    nothing it prints can fill the pipe and stall it."""
    ready = threading.Event()

    def read():
        for line in proc.stdout:
            if line.strip() == "ready":
                ready.set()
        ready.set()

    threading.Thread(target=read, name=f"client {proc.pid} output", daemon=True).start()
    return ready


def run_clients(specs: Sequence, folders: Sequence[Path], cores, timeout_s: float) -> list[Optional[str]]:
    """Run robot clients (`ClientSpec`s with `wait_for_go`, each written to its folder) at once, each
    in a process of its own pinned to `cores`: every one connects, then all start together.
    Returns, per client, None or why it failed (one that is not done within `timeout_s` is killed)."""
    env = dict(os.environ, **dict.fromkeys(THREAD_VARS, "1"))
    procs, errs = [], []
    deadline = time.monotonic() + timeout_s
    try:
        for spec, folder in zip(specs, folders):
            spec_path = folder / "spec.json"
            write_text(spec_path, spec.model_dump_json(indent=2))
            errs.append(folder / "client.stderr")
            with open(errs[-1], "wb") as err:
                procs.append(
                    subprocess.Popen(
                        [*CLIENT, str(spec_path)],
                        preexec_fn=pinned(cores),
                        env=env,
                        stdin=subprocess.PIPE,
                        stdout=subprocess.PIPE,
                        stderr=err,
                        text=True,
                    )
                )
        readies = [_ready(proc) for proc in procs]
        for ready in readies:  # "ready" from each, or the end of a client that failed before it connected
            ready.wait(max(0.0, deadline - time.monotonic()))
        for proc in procs:
            if proc.poll() is None:
                proc.stdin.write("go\n")
                proc.stdin.flush()
        out: list[Optional[str]] = []
        for proc, err in zip(procs, errs):
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                out.append(f"the run did not finish within {timeout_s:.0f} s")
                continue
            out.append(None if proc.returncode == 0 else _client_failure(proc, err))
        return out
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


@contextmanager
def stop_on_sigterm() -> Iterator[None]:
    """While inside, SIGTERM raises `Terminated` (a KeyboardInterrupt) in the
    main thread, as SIGINT does: without it SIGTERM ends Python at once and
    the `finally` that stops the server and the robot client never runs.
    Outside the main thread signals cannot be handled, and nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def raise_terminated(signum, frame):
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class ServerProcess:
    """One policy server process, kept alive while `supervising`."""

    def __init__(self, cmd: list[str], host: str, port: int, stderr_path: Path, ready_timeout_s: float = 600.0) -> None:
        self.cmd, self.host, self.port = cmd, host, port
        self.stderr_path = stderr_path
        self.ready_timeout_s = ready_timeout_s
        self.proc: Optional[subprocess.Popen] = None
        self.restarts = 0
        self._supervising = False
        self._watcher: Optional[threading.Thread] = None

    @property
    def uri(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def start(self) -> None:
        self._spawn()
        self.wait_ready()
        self._supervising = True
        self._watcher = threading.Thread(target=self._watch, name="server supervisor", daemon=True)
        self._watcher.start()

    def _spawn(self) -> None:
        self.stderr_path.parent.mkdir(parents=True, exist_ok=True)
        err = open(self.stderr_path, "ab")
        self.proc = subprocess.Popen(self.cmd, stdout=subprocess.DEVNULL, stderr=err, env=dict(os.environ))

    def wait_ready(self) -> None:
        wait_ready(self.host, self.port, self.ready_timeout_s, self.proc, poll_s=0.1, stderr_path=self.stderr_path)

    def _watch(self) -> None:
        while self._supervising:
            proc = self.proc
            code = proc.wait()
            if not self._supervising:
                return
            self.restarts += 1
            print(f"vlatime validate: server exited ({code}); restarting", file=sys.stderr)
            self._spawn()
            try:
                self.wait_ready()
            except VlatimeError as e:
                print(f"vlatime validate: {e}", file=sys.stderr)
                return

    def stop(self) -> None:
        self._supervising = False
        proc = self.proc
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
