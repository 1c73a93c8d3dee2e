"""`vlatime serve --batching`: many connections' pieces of one kind run as one batched forward.

A batch of one is today's FIFO lane to the bit (fp32), several connections at
once are batched by kind and each still gets its own actions, and every
batch is logged with its members and its span."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from serverproc import start_server, stop_server

pytestmark = pytest.mark.torch

CHUNK, STEPS = 4, 3  # pi05 tiny


def _obs(seed: int, **extra):
    rng = np.random.default_rng(seed)
    return {
        "observation/image": rng.integers(0, 256, (224, 224, 3), dtype=np.uint8),
        "observation/wrist_image": rng.integers(0, 256, (224, 224, 3), dtype=np.uint8),
        "observation/state": rng.standard_normal(8),
        "prompt": "pick up the cube",
        **extra,
    }


def _requests(seed: int) -> list[tuple[dict, int]]:
    """Every job kind the batching lanes run (chunk, held prefix, RTC, stream, gated stream, plain)."""
    prev = np.full((CHUNK, 7), 0.1, np.float32)
    gate = {"pending_sum": np.zeros(7, np.float32), "eta": 1e9}
    return [
        (_obs(seed, **{"vlatime/job": "chunk", "vlatime/obs": 1, "vlatime/steps": STEPS}), 1),
        (_obs(seed + 1, **{"vlatime/job": "chunk", "vlatime/obs": 2, "vlatime/prev": prev, "vlatime/frozen": 2}), 1),
        (
            _obs(
                seed + 2,
                **{"vlatime/job": "guided_chunk", "vlatime/obs": 3, "vlatime/prev": prev, "vlatime/frozen": 1},
            ),
            1,
        ),
        (_obs(seed + 3, **{"vlatime/job": "stream", "vlatime/obs": 4, "vlatime/h": 3}), 3),
        (_obs(seed + 4, **{"vlatime/job": "stream", "vlatime/obs": 5, "vlatime/gate": gate}), CHUNK),
        (_obs(seed + 5), 1),
    ]


def _answers(url: str, seed: int) -> list[dict]:
    from vlatime.transport.wire_client import WireClient

    with WireClient(url) as c:
        return [f for req, n in _requests(seed) for f in c.request(req, n, timeout_s=120)]


@pytest.fixture(scope="module")
def servers(tmp_path_factory):
    pytest.importorskip("torch")
    pytest.importorskip("openpi_client")
    tmp = tmp_path_factory.mktemp("batched")
    out = {}
    try:
        for name, args in (
            ("fifo", ()),
            ("continuous", ("--batching", "continuous")),
            ("static", ("--batching", "static:3:500")),
        ):
            out[name] = start_server(tmp, "--dtype", "fp32", *args)
        yield out
    finally:
        for s in out.values():
            stop_server(s.proc)


def _log(served) -> list[dict]:
    from vlatime.runtime.logs import read

    return list(read(served.log))


def test_one_connection_on_a_batching_server_gets_the_fifo_answers_to_the_bit(servers):
    # First in the module: a server's noise seeds count its requests, so the three servers must
    # have answered the same requests before, here none.
    fifo = _answers(servers["fifo"].url, 0)
    for name in ("continuous", "static"):
        got = _answers(servers[name].url, 0)
        assert [f["actions"].tobytes() for f in got] == [f["actions"].tobytes() for f in fifo]
        assert [sorted(f) for f in got] == [sorted(f) for f in fifo]
        assert [[s for s, _, _ in f["vlatime/spans"]] for f in got] == [
            [s for s, _, _ in f["vlatime/spans"]] for f in fifo
        ]


def test_metadata_and_header_name_the_policy_only_when_it_batches(servers):
    from vlatime.transport.wire_client import WireClient

    metas = {}
    for name in ("fifo", "continuous", "static"):
        with WireClient(servers[name].url) as c:
            metas[name] = c.metadata
    assert "batching" not in metas["fifo"]
    assert metas["continuous"]["batching"] == "continuous" and metas["static"]["batching"] == "static:3:500"
    assert "batching" not in _log(servers["fifo"])[0]
    assert _log(servers["continuous"])[0]["batching"] == "continuous"


@pytest.mark.parametrize("name", ["continuous", "static"])
def test_connections_at_once_are_batched_by_kind_and_each_gets_its_own_answers(servers, name):
    got: dict[int, list] = {}
    run = lambda i: got.__setitem__(i, _answers(servers[name].url, 10 * i))  # noqa: E731
    threads = [threading.Thread(target=run, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(300)
    for i in range(3):
        alone = _answers(servers["fifo"].url, 10 * i)
        assert [f["actions"].shape for f in got[i]] == [f["actions"].shape for f in alone]
        assert all(np.isfinite(f["actions"]).all() for f in got[i])
        # A stream's actions follow from its observation and state alone (no noise): the batched
        # forwards give each connection what the FIFO lane gives it.
        for a, b in zip(got[i], alone):
            if "index" in a:
                np.testing.assert_allclose(a["actions"], b["actions"], rtol=1e-4, atol=1e-6)
    batches = [r for r in _log(servers[name]) if r["kind"] == "batch"]
    assert {r["pass"] for r in batches} >= {"observe", "expert_step_chunk", "guided_step", "expert_step"}
    big = [r for r in batches if r["size"] > 1]
    assert big, "three connections at once never shared a batch"
    for r in big:
        conns = [c for c, _ in r["members"]]
        assert len(set(conns)) == len(conns)  # one piece per connection in a batch
        assert r["t0_ns"] <= r["t1_ns"]
    if name == "static":
        # A static batch waits for three passes of its kind or 500 ms: the first observes fill it.
        assert max(r["size"] for r in batches) == 3
