"""`vlatime serve` under hostile input: refused dtypes, every limit, a stop
that finishes whatever runs. Each refusal is answered (an error frame, or the
connection closed) and an honest client is served after it."""

from __future__ import annotations

import signal
import time
import warnings

import msgpack
import numpy as np
import pytest

from serverproc import start_server, stop_server

pytestmark = pytest.mark.torch

CHUNK = 4  # pi05 tiny
LIMITS = (
    "--max-connections",
    "4",
    "--max-sessions",
    "2",
    "--idle-timeout-s",
    "4",
    "--max-frame-mb",
    "1",
    "--max-image-side",
    "256",
    "--max-steps",
    "5",
    "--max-h",
    "6",
    "--max-latency-ms",
    "200",
)


@pytest.fixture(scope="module", params=["fifo", "continuous"])
def served(request, tmp_path_factory):
    """One pi05 tiny server with small limits for the whole module, per batching policy: a
    batching server keeps every limit."""
    pytest.importorskip("torch")
    pytest.importorskip("openpi_client")
    s = start_server(tmp_path_factory.mktemp("limits"), *LIMITS, "--batching", request.param)
    yield s
    stop_server(s.proc)


def _obs(**extra):
    rng = np.random.default_rng(0)
    return {
        "observation/image": rng.integers(0, 256, (224, 224, 3), dtype=np.uint8),
        "observation/wrist_image": rng.integers(0, 256, (224, 224, 3), dtype=np.uint8),
        "observation/state": np.zeros(8, np.float32),
        "prompt": "pick up the cube",
        **extra,
    }


def _client(served):
    from vlatime.transport.wire_client import WireClient

    return WireClient(served.url)


def honest(served) -> None:
    """The stock openpi client, on a connection of its own, gets its chunk."""
    from openpi_client.websocket_client_policy import WebsocketClientPolicy

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        policy = WebsocketClientPolicy(host="127.0.0.1", port=served.port)
    try:
        reply = policy.infer(_obs())
    finally:
        policy._ws.close()  # the stock client never closes its connection, and this server allows 4
    assert reply["actions"].shape == (CHUNK, 7)


def _log(served):
    from vlatime.runtime.logs import read as read_log

    return list(read_log(served.log))


def _raw(dtype, shape, data: bytes) -> dict:
    return {b"__ndarray__": True, b"data": data, b"dtype": dtype, b"shape": shape}


def _frame(request: dict) -> bytes:
    from openpi_client import msgpack_numpy

    return msgpack.packb(request, default=msgpack_numpy.pack_array)


REFUSED = {"object": "|O", "void": "|V8", "string": "|S8", "unicode": "<U2", "structured": "<f4,<i4"}
KEYS = {
    "observation/state": lambda a: _obs(**{"observation/state": a}),
    "vlatime/job": lambda a: _obs(**{"vlatime/job": a}),
    "vlatime/gate pending_sum": lambda a: _obs(
        **{"vlatime/job": "stream", "vlatime/gate": {"pending_sum": a, "eta": 1.0}}
    ),
    "vlatime/prev": lambda a: _obs(**{"vlatime/job": "guided_chunk", "vlatime/prev": a}),
}


@pytest.mark.parametrize("key", KEYS)
def test_refused_dtypes_get_an_error_frame_and_service_goes_on(served, key):
    from vlatime.transport.wire_client import ServerError

    with _client(served) as c:
        for name, dtype in REFUSED.items():
            # Non-zero bytes: as object pointers they would be dereferenced.
            c.send_raw(_frame(KEYS[key](_raw(dtype, [CHUNK, 7] if key == "vlatime/prev" else [8], b"\x41" * 448))))
            with pytest.raises(ServerError, match="refused array dtype") as e:
                c.recv(timeout_s=30)
            assert "\n" not in str(e.value), name
        (ok,) = c.request(_obs(**{"vlatime/job": "chunk", "vlatime/obs": 1}), timeout_s=60)
        assert ok["actions"].shape == (CHUNK, 7)
    assert served.proc.poll() is None
    honest(served)


@pytest.mark.parametrize(
    "extra, words",
    [
        ({"vlatime/steps": 6}, "--max-steps 5"),
        ({"vlatime/job": "stream", "vlatime/h": 7}, "--max-h 6"),
        ({"vlatime/job": "get_actions", "vlatime/inference_latency_ms": 1e12}, "--max-latency-ms 200"),
        ({"vlatime/session": "s" * 300}, "at most 256 characters"),
        ({"observation/image": np.zeros((257, 10, 3), np.uint8)}, "--max-image-side 256"),
    ],
)
def test_counts_durations_and_images_over_their_limit_are_refused(served, extra, words):
    from vlatime.transport.wire_client import ServerError

    with _client(served) as c:
        with pytest.raises(ServerError, match=words):
            c.request(_obs(**extra), timeout_s=30)
        (ok,) = c.request(_obs(**{"vlatime/steps": 5}), timeout_s=60)
        assert ok["actions"].shape == (CHUNK, 7)
    assert any(r["kind"] == "refused" and words in r["what"] for r in _log(served))


def test_a_frame_over_the_limit_closes_its_connection_only(served):
    from websockets.exceptions import ConnectionClosed

    with _client(served) as c:
        c.send_raw(b"\x00" * (2 << 20))
        with pytest.raises(ConnectionClosed) as e:
            c.recv(timeout_s=30)
    assert e.value.rcvd.code == 1009
    honest(served)
    assert any(r["kind"] == "refused" and "--max-frame-mb" in r["what"] for r in _log(served))


def test_sessions_are_bounded(served):
    from vlatime.transport.wire_client import ServerError

    def post(c, name):
        return c.request(_obs(**{"vlatime/job": "post", "vlatime/session": name}), timeout_s=30)

    with _client(served) as c:
        names = [f"bounded-{i}" for i in range(3)]
        with pytest.raises(ServerError, match="too many sessions"):
            for name in names:
                post(c, name)
        # The sessions that exist keep working.
        assert post(c, names[0])[0]["vlatime/accepted"] in (True, False)
    honest(served)


def test_a_get_actions_with_nothing_posted_times_out_with_an_error(served):
    from vlatime.transport.wire_client import ServerError

    ask = {"vlatime/job": "get_actions", "vlatime/session": "bounded-0", "vlatime/obs": -1}
    with _client(served) as c:
        c.request(_obs(**{"vlatime/job": "post", "vlatime/session": "bounded-0", "vlatime/must_go": True}))
        (r,) = c.request(dict(ask), timeout_s=60)  # whatever waited is taken
        assert r["actions"].shape == (CHUNK, 7)
        with pytest.raises(ServerError, match="no observation was posted within 4 s"):
            c.request(dict(ask), timeout_s=60)


def test_an_idle_connection_is_closed(served):
    from websockets.exceptions import ConnectionClosed

    with _client(served) as c:
        t0 = time.monotonic()
        with pytest.raises(ConnectionClosed) as e:
            c.recv(timeout_s=60)
    assert e.value.rcvd.code == 1000 and e.value.rcvd.reason == "idle"
    assert time.monotonic() - t0 >= 3.5
    honest(served)


def test_connections_are_bounded_and_a_freed_slot_is_served(served):
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    held = [_client(served) for _ in range(4)]
    try:
        with connect(served.url, compression=None, max_size=None) as extra:
            with pytest.raises(ConnectionClosed) as e:
                extra.recv(timeout=30)
        assert e.value.rcvd.code == 1013
    finally:
        for c in held:
            c.close()
    end = time.monotonic() + 30
    while True:  # the closed connections' handlers give their slots back on their own threads
        try:
            honest(served)
            break
        except Exception:
            if time.monotonic() > end:
                raise
            time.sleep(0.1)
    assert any(r["kind"] == "refused" and "--max-connections" in r["what"] for r in _log(served))


@pytest.mark.parametrize("batching", ["fifo", "static:2:50", "continuous"])
def test_a_stop_finishes_in_seconds_whatever_runs(tmp_path, batching):
    """SIGTERM while a stream runs, chunks queue behind it, a get_actions long-polls
    and another sleeps out its latency floor: the process exits, rc 0."""
    pytest.importorskip("torch")
    from vlatime.transport.wire_client import WireClient

    s = start_server(tmp_path, "--max-steps", "50", "--max-h", "100", "--batching", batching)
    clients = [WireClient(s.url) for _ in range(5)]
    try:
        clients[0].send(_obs(**{"vlatime/job": "stream", "vlatime/h": 100}))
        clients[0].recv(timeout_s=60)
        for c in clients[1:3]:
            c.send(_obs(**{"vlatime/steps": 50}))
        clients[3].send({"vlatime/job": "get_actions", "vlatime/session": "nobody", "vlatime/obs": -1})
        clients[4].request(_obs(**{"vlatime/job": "post", "vlatime/session": "late"}), timeout_s=60)
        clients[4].send(
            {
                "vlatime/job": "get_actions",
                "vlatime/session": "late",
                "vlatime/obs": -2,
                "vlatime/inference_latency_ms": 1000.0,
            }
        )
        s.proc.send_signal(signal.SIGTERM)
        rc = s.proc.wait(timeout=60)  # before the bounds, it never exited
    finally:
        for c in clients:
            try:
                c.close()
            except Exception:
                pass
        stop_server(s.proc)
    assert rc == 0
