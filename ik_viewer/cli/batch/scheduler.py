"""``--scheduler ADDRESS``: the address checked, and the scheduler asked whether it is one, before Dask is.

:func:`scheduler_address` refuses an empty or malformed address. :func:`probe` connects to a ``tcp://``
address and reads, within one deadline, the handshake that a Dask scheduler sends to every new connection
(its length, its frames, decoded by ``distributed.protocol``): a port that refuses, one that accepts and
never answers or stops half-way (Dask's own connect can wait forever there), and one that answers with
something else (an HTTP server's reply, which Dask would read as a length of exabytes) are each one error
before ``distributed.Client`` is made. Other schemes (``tls://``, ``ucx://``) are left to Dask.
"""

from __future__ import annotations

import socket
import struct
import time

from ik_viewer.errors import IKViewerError

HANDSHAKE_BYTES = 1 << 20
"""The largest handshake a Dask scheduler sends (its real one is a few hundred bytes)."""

_LENGTH = struct.Struct("Q")  # distributed.comm.tcp: a message starts with its length, native unsigned 64 bits


def scheduler_address(text: str | None) -> str | None:
    """``--scheduler``'s value, checked: None when not given.

    Raises:
        IKViewerError: An empty value, or a ``tcp://`` address without a host and a port number.
    """
    if text is None:
        return None
    address = text.strip()
    if not address:
        raise IKViewerError("--scheduler needs an address, tcp://HOST:PORT (got an empty value)")
    if _host_port(address) is None and _scheme(address) == "tcp":
        raise IKViewerError(f"--scheduler {address!r}: expected tcp://HOST:PORT")
    return address


def _scheme(address: str) -> str:
    scheme, sep, _ = address.partition("://")
    return scheme.lower() if sep else "tcp"


def _host_port(address: str) -> tuple[str, int] | None:
    rest = address.partition("://")[2] if "://" in address else address
    host, sep, port = rest.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        return None
    return host, int(port)


def probe(address: str, seconds: float) -> None:
    """Refuse ``address`` unless something there answers as a Dask scheduler does, within ``seconds``.

    Raises:
        IKViewerError: ``cannot reach the Dask scheduler at ADDRESS: why``.
    """
    where = _host_port(address)
    if _scheme(address) != "tcp" or where is None:
        return
    deadline = time.monotonic() + seconds
    try:
        with socket.create_connection(where, timeout=seconds) as sock:
            _handshake(sock, deadline)
    except TimeoutError:
        raise _unreachable(
            address, f"no Dask handshake within {seconds:g} s (is it a Dask scheduler's port?)"
        ) from None
    except _NotDask:
        raise _unreachable(
            address, "it answers, but not as a Dask scheduler does (another service on that port?)"
        ) from None
    except EOFError:
        raise _unreachable(address, "it closed the connection without a Dask handshake") from None
    except OSError as e:
        raise _unreachable(address, e.strerror or str(e)) from None


class _NotDask(Exception):
    """What was read is not a Dask handshake."""


def _handshake(sock: socket.socket, deadline: float) -> None:
    """Read one Dask message from ``sock`` (as ``distributed.comm.tcp`` reads one) and decode it.

    Raises:
        TimeoutError: Not all of it by ``deadline``.
        EOFError: The connection closed first.
        _NotDask: Lengths past :data:`HANDSHAKE_BYTES`, or frames that do not decode to a handshake.
    """
    from distributed.protocol import loads
    from distributed.protocol.utils import unpack_frames

    (length,) = _LENGTH.unpack(_read(sock, _LENGTH.size, deadline))
    if not 0 < length <= HANDSHAKE_BYTES:
        raise _NotDask
    try:
        frames, missing = unpack_frames(_read(sock, length, deadline), partial=True)
    except (ValueError, struct.error):
        raise _NotDask from None
    if sum(missing) > HANDSHAKE_BYTES:
        raise _NotDask
    frames += [memoryview(_read(sock, n, deadline)) for n in missing]
    try:
        message = loads(frames)
    except Exception:  # whatever the decoder raises on junk
        raise _NotDask from None
    if not isinstance(message, dict):
        raise _NotDask


def _read(sock: socket.socket, n: int, deadline: float) -> bytes:
    data = bytearray()
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        piece = sock.recv(min(n - len(data), 1 << 16))
        if not piece:
            raise EOFError
        data += piece
    return bytes(data)


def _unreachable(address: str, why: str) -> IKViewerError:
    return IKViewerError(f"cannot reach the Dask scheduler at {address}: {why}")
