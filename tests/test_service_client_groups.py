"""The connection layer counts a client as the worker pool does: an IPv6 address by its /64.

One user holds a whole /64 (millions of addresses): counted per address, each would get its own
``max_connections_per_client``. The protocol is driven as uvicorn drives it (``connection_made``
with a transport whose peer is an IPv6 address), without a socket: loopback has only ``::1``.
"""

from __future__ import annotations

import asyncio
import dataclasses

from uvicorn.config import Config
from uvicorn.server import ServerState

from jacserve.service.protocol import ConnectionGuard, protocol_class
from jacserve.service.settings import Settings


class _Transport(asyncio.Transport):
    """A transport with a peer address, that records whether it was closed."""

    def __init__(self, peer: str) -> None:
        super().__init__()
        self.peer = (peer, 50000)
        self.closed = False

    def get_extra_info(self, name, default=None):
        return {"peername": self.peer, "sockname": ("::1", 8000)}.get(name, default)

    def is_closing(self) -> bool:
        return self.closed

    def close(self) -> None:
        self.closed = True

    def write(self, data) -> None:
        pass

    def get_write_buffer_size(self) -> int:
        return 0

    def set_write_buffer_limits(self, high=None, low=None) -> None:
        pass

    def pause_reading(self) -> None:
        pass

    def resume_reading(self) -> None:
        pass


def _connect_all(peers: list[str], per_client: int) -> tuple[ConnectionGuard, list[_Transport]]:
    """Open one idle connection from each peer, in order, under ``max_connections_per_client``."""
    guard = ConnectionGuard(dataclasses.replace(Settings(), max_connections_per_client=per_client))
    protocol = protocol_class(guard)
    config = Config(app=lambda scope, receive, send: None, factory=False)
    config.load()
    state = ServerState()
    transports = []

    async def run() -> None:
        for peer in peers:
            transport = _Transport(peer)
            protocol(config=config, server_state=state, app_state={}).connection_made(transport)
            transports.append(transport)

    asyncio.run(run())
    return guard, transports


def test_addresses_of_one_ipv6_64_share_one_per_client_cap():
    one = ["2001:db8:1:2::1", "2001:db8:1:2::2", "2001:db8:1:2:ffff::3"]
    guard, transports = _connect_all([*one, "2001:db8:1:3::1"], per_client=2)
    # The third address of the /64 is over that client's cap of 2: its oldest idle connection goes.
    assert [t.closed for t in transports] == [True, False, False, False]
    assert dict(guard.per_client) == {"2001:db8:1:2::/64": 2, "2001:db8:1:3::/64": 1}
    assert guard.open == 3


def test_ipv4_addresses_are_clients_each_and_a_mapped_one_is_its_ipv4_address():
    guard, transports = _connect_all(["192.0.2.1", "192.0.2.2", "::ffff:192.0.2.1"], per_client=1)
    # 192.0.2.1 reached over a dual-stack socket is the same client: its first connection goes.
    assert [t.closed for t in transports] == [True, False, False]
    assert dict(guard.per_client) == {"192.0.2.1": 1, "192.0.2.2": 1}
