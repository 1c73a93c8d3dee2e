"""The live client logs a request once it is written, so the log measures the robot's `send`."""

from __future__ import annotations

import time
from types import SimpleNamespace

from vlatime.runtime.client.remote import LiveServer, _Pending
from vlatime.transport import protocol

WRITE_S = 0.003


class _SlowLink:
    def send(self, payload: dict) -> bool:
        time.sleep(WRITE_S)  # encoding and writing a request, as the control thread does
        return True


class _World:
    def __init__(self) -> None:
        self.env = SimpleNamespace(now=0.0)
        self.logged: list[tuple[int, int, int]] = []

    def log_send(self, obs: int, payload: dict, done_ns=None) -> None:
        self.logged.append((obs, payload[protocol.SENT_NS], done_ns))


def test_a_request_is_logged_from_its_stamp_to_its_write():
    world = _World()
    server = LiveServer(world, "ws://127.0.0.1:1")
    server._links["main"] = _SlowLink()
    server._send(_Pending(3, "main", {protocol.OBS: 3}))
    ((obs, stamped, written),) = world.logged
    assert obs == 3 and written - stamped >= WRITE_S * 1e9
    assert 3 in server._pending  # awaiting its answer
