"""Whether this machine can listen on a host and TCP port now, and if not why, in one line; and listening.

``jacserve serve`` and ``jacserve view`` ask before their server starts (before any worker process or
model), so a port in use, an address that is not this machine's or a port that needs privileges is
one line of their own, not the server's log. The check binds as asyncio's server does (every address
the host resolves to, ``SO_REUSEADDR``, IPv6 sockets IPv6 only) and closes the sockets at once.

:func:`listen_early` binds the same way and listens, for a server that opens its port before its
application has started: the kernel then completes the TCP handshakes of the clients that connect
meanwhile, and their requests wait in the backlog until the server serves them.
"""

from __future__ import annotations

import errno
import socket

__all__ = ["listen_early", "listen_problem"]


def listen_problem(host: str, port: int) -> str | None:
    """``None`` if ``host:port`` can be listened on now; else one line saying why not.

    Args:
        host: the address or name given with ``--host`` (``0.0.0.0``: every IPv4 interface).
        port: the TCP port given with ``--port``, 0-65535 (0: any free port; the callers check the range).
    """
    where = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
    try:
        addresses = socket.getaddrinfo(host or None, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError):
        return (
            f"cannot listen on {where}: --host {host} is not a known host name or address; "
            "give an address of this machine (127.0.0.1, ::1, or 0.0.0.0 for every interface)"
        )
    for family, kind, proto, _, address in addresses:
        try:
            with socket.socket(family, kind, proto) as sock:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                if family == socket.AF_INET6 and hasattr(socket, "IPV6_V6ONLY"):
                    sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
                sock.bind(address)
        except OSError as exc:
            return f"cannot listen on {where}: {_why(exc, host, port)}"
    return None


def _why(exc: OSError, host: str, port: int) -> str:
    """The reason a bind failed, and what to do about it."""
    if exc.errno == errno.EADDRINUSE:
        return f"port {port} is in use; choose another --port (0: any free port)"
    if exc.errno == errno.EADDRNOTAVAIL:
        return (
            f"{host} is not an address of this machine; --host takes one of its own addresses "
            "(127.0.0.1 or ::1 for this machine only, 0.0.0.0 for every interface)"
        )
    if exc.errno in (errno.EACCES, errno.EPERM):
        return (
            f"no permission to listen on port {port} (ports below 1024 need privileges); "
            "choose another --port"
        )
    return f"{exc.strerror or exc}"


def listen_early(host: str, port: int, backlog: int) -> list[socket.socket] | None:
    """Listening sockets on ``host:port`` as asyncio's server would open them, or ``None``.

    Every address a literal ``host`` (an IPv4 or IPv6 address, or ``0.0.0.0``/``::``) resolves to,
    with ``SO_REUSEADDR`` and IPv6 sockets IPv6 only, listening with ``backlog``. ``None`` (nothing
    left open) for a host name, which the server resolves itself, or when a bind fails (the server
    then binds, and says why it cannot, itself).
    """
    import ipaddress

    try:
        ipaddress.ip_address(host)
    except ValueError:
        return None
    try:
        addresses = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError):
        return None
    sockets: list[socket.socket] = []
    try:
        for family, kind, proto, _, address in addresses:
            sock = socket.socket(family, kind, proto)
            sockets.append(sock)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if family == socket.AF_INET6 and hasattr(socket, "IPV6_V6ONLY"):
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            sock.bind(address)
            if port == 0:  # one free port for every address: the first one's
                port = sock.getsockname()[1]
            sock.listen(backlog)
    except OSError:
        for sock in sockets:
            sock.close()
        return None
    return sockets
