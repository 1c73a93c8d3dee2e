"""The network emulator: every frame forwarded after the link's time for it, in order, or dropped, and logged."""

from __future__ import annotations

import subprocess
import threading
import time

import pytest

from vlatime.profile.distributions import Constant, LogNormal
from vlatime.runtime.logs import read as read_log
from vlatime.simulate.network import Link
from vlatime.validate.netem import command
from vlatime.validate.supervise import free_port, wait_ready

pytest.importorskip("websockets")


@pytest.fixture
def echo():
    """A websocket server that sends every frame straight back."""
    from websockets.sync.server import serve

    def handler(ws):
        for msg in ws:
            ws.send(msg)

    port = free_port()
    server = serve(handler, "127.0.0.1", port, compression=None, max_size=None)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"ws://127.0.0.1:{port}"
    server.shutdown()


def _proxy(tmp_path, upstream: str, link: Link, seed: int = 0):
    port = free_port()
    log = tmp_path / "netem.jsonl"
    proc = subprocess.Popen(command(port, upstream, link, str(log), seed), stderr=subprocess.PIPE, text=True)
    try:
        wait_ready("127.0.0.1", port, 60, proc)
    except Exception:
        proc.kill()
        raise
    return proc, f"ws://127.0.0.1:{port}", log


def _stop(proc):
    proc.terminate()
    proc.wait(timeout=20)


def _frames(log):
    return [r for r in read_log(log) if r.get("kind") == "frame"]


def test_each_frame_takes_the_links_time_each_way(tmp_path, echo):
    from websockets.sync.client import connect

    link = Link(id="slow", latency=Constant(value_ms=40.0), uplink_mbps=8.0)  # 1 ms per 1000 bytes up
    proc, uri, log = _proxy(tmp_path, echo, link)
    try:
        with connect(uri, compression=None, max_size=None) as ws:
            for size in (10, 20_000):
                t0 = time.monotonic()
                ws.send(b"x" * size)
                assert ws.recv(timeout=30) == b"x" * size
                # 40 ms up plus its bytes over 8 Mbit/s, 40 ms down: never sooner
                assert time.monotonic() - t0 >= (80.0 + size * 8 / 8e3) / 1e3
    finally:
        _stop(proc)
    frames = _frames(log)
    assert [(f["dir"], f["bytes"]) for f in frames] == [("up", 10), ("down", 10), ("up", 20_000), ("down", 20_000)]
    for f in frames:
        assert not f["dropped"] and f["t_out_ns"] - f["t_in_ns"] >= f["delay_ms"] * 1e6 * 0.999
    assert frames[2]["delay_ms"] == pytest.approx(40.0 + 20_000 * 8 / 8e3)
    header = next(read_log(log))
    assert header["role"] == "netem" and header["link"]["id"] == "slow"


def test_jitter_never_reorders_a_connections_frames(tmp_path, echo):
    from websockets.sync.client import connect

    link = Link(id="jittery", latency=LogNormal(median_ms=3.0, sigma=1.0))
    proc, uri, log = _proxy(tmp_path, echo, link, seed=3)
    try:
        with connect(uri, compression=None, max_size=None) as ws:
            for i in range(30):
                ws.send(str(i))
            got = [int(ws.recv(timeout=30)) for _ in range(30)]
    finally:
        _stop(proc)
    assert got == list(range(30))
    delays = [f["delay_ms"] for f in _frames(log) if f["dir"] == "up"]
    assert len(set(delays)) > 20  # drawn per frame


def test_a_lossy_link_drops_frames_and_logs_each_drop(tmp_path, echo):
    from websockets.sync.client import connect

    link = Link(id="lossy", loss=0.5)
    proc, uri, log = _proxy(tmp_path, echo, link, seed=1)
    try:
        with connect(uri, compression=None, max_size=None) as ws:
            for i in range(40):
                ws.send(str(i))
            ws.send("end")
            got = []
            end = time.monotonic() + 5
            while time.monotonic() < end:
                try:
                    got.append(ws.recv(timeout=0.5))
                except TimeoutError:
                    break
    finally:
        _stop(proc)
    frames = _frames(log)
    up = [f for f in frames if f["dir"] == "up"]
    assert len(up) == 41
    dropped = [f for f in frames if f["dropped"]]
    assert 0 < len(dropped) < len(frames)
    assert all(f["t_out_ns"] is None and f["delay_ms"] is None for f in dropped)
    delivered_down = [f for f in frames if f["dir"] == "down" and not f["dropped"]]
    assert len(got) == len(delivered_down)
    numbers = [int(x) for x in got if x != "end"]
    assert numbers == sorted(numbers)
