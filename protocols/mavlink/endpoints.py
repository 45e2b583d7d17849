"""asyncio transports for MAVLink byte streams, with pymavlink-style connection strings.

Connection strings (as MAVProxy / pymavlink spell them):

=====================================  =========================================================
``tcp:HOST:PORT``                      TCP client; reconnects by itself with backoff
``tcpin:HOST:PORT``                    TCP server; every client is a peer (ArduPilot SITL: 5760)
``udpin:HOST:PORT`` / ``udp:HOST:PORT``  UDP listener; replies go to every peer heard recently
``udpout:HOST:PORT``                   UDP sender to HOST:PORT (receives the replies)
``/dev/ttyUSB0,57600``                 serial port at a baud rate (also ``serial:/dev/ttyUSB0:57600``)
=====================================  =========================================================

These adapters move bytes only; framing lives in :mod:`protocols.mavlink.codec` (sans-I/O).  Incoming
bytes are handed to ``on_data(data, peer)`` on the event loop; ``send(data)`` never blocks and never
raises (a failed send is counted).  Nothing here does a blocking receive.
"""

from __future__ import annotations

import asyncio
import logging
import os
import time
from dataclasses import dataclass
from typing import Callable, Union

from protocols.netutil import cancel_and_wait

log = logging.getLogger(__name__)

OnData = Callable[[bytes, str], None]
OnPeer = Callable[[str], None]

# A UDP peer we have not heard from for this long is no longer sent to (udpin).
UDP_PEER_TIMEOUT_S = 30.0
# Bound on bytes queued towards one slow TCP/serial peer before we drop (the link is lossy anyway).
MAX_WRITE_BUFFER_BYTES = 1 << 20


@dataclass(frozen=True, slots=True)
class EndpointSpec:
    kind: str          # "tcp" | "tcpin" | "udpin" | "udpout" | "serial"
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def url(self) -> str:
        if self.kind == "serial":
            return f"{self.device},{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


def parse_url(url: str) -> EndpointSpec:
    """Parse a pymavlink-style connection string; raises ValueError with the reason."""
    if not isinstance(url, str) or not url.strip():
        raise ValueError("empty MAVLink connection string")
    s = url.strip()
    if s.startswith("/dev/") or s.startswith("serial:") or s.upper().startswith("COM"):
        body = s[len("serial:"):] if s.startswith("serial:") else s
        if "," in body:
            device, _, baud_s = body.rpartition(",")
        elif body.count(":") >= 1 and not body.upper().startswith("COM"):
            device, _, baud_s = body.rpartition(":")
        else:
            device, baud_s = body, "57600"
        try:
            baud = int(baud_s)
        except ValueError:
            raise ValueError(f"bad baud rate {baud_s!r} in {url!r}") from None
        if baud <= 0:
            raise ValueError(f"baud rate must be positive in {url!r}")
        return EndpointSpec("serial", device=device, baud=baud)
    kind, sep, rest = s.partition(":")
    if not sep:
        raise ValueError(f"MAVLink connection string {url!r} needs KIND:HOST:PORT or /dev/tty...,BAUD")
    kind = kind.lower()
    if kind == "udp":
        kind = "udpin"
    if kind not in ("tcp", "tcpin", "udpin", "udpout"):
        raise ValueError(f"unknown MAVLink connection kind {kind!r} in {url!r} "
                         "(tcp, tcpin, udp, udpin, udpout, or a serial device)")
    host, sep, port_s = rest.rpartition(":")
    if not sep or not host:
        raise ValueError(f"MAVLink connection string {url!r} needs HOST:PORT")
    try:
        port = int(port_s)
    except ValueError:
        raise ValueError(f"bad port {port_s!r} in {url!r}") from None
    if not (0 <= port <= 65535) or (port == 0 and kind in ("tcp", "udpout")):
        raise ValueError(f"port out of range in {url!r}")
    return EndpointSpec(kind, host=host.strip("[]"), port=port)


@dataclass
class EndpointStats:
    bytes_in: int = 0
    bytes_out: int = 0
    connects: int = 0
    disconnects: int = 0
    send_errors: int = 0
    dropped_sends: int = 0


class Endpoint:
    """Base class: one MAVLink link (possibly several peers)."""

    def __init__(self, spec: EndpointSpec, on_data: OnData,
                 on_connect: OnPeer | None = None, on_disconnect: OnPeer | None = None) -> None:
        self.spec = spec
        self._on_data = on_data
        self._on_connect = on_connect
        self._on_disconnect = on_disconnect
        self.stats = EndpointStats()
        self._closed = False
        self.last_error: str | None = None      # why the last connect attempt failed (None: it did not)

    # subclasses override
    @property
    def peer_count(self) -> int:  # pragma: no cover - trivial
        return 0

    @property
    def connected(self) -> bool:
        return self.peer_count > 0

    @property
    def local_port(self) -> int:
        return self.spec.port

    def send(self, data: bytes) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    async def close(self) -> None:  # pragma: no cover - overridden
        self._closed = True

    # helpers for subclasses
    def _deliver(self, data: bytes, peer: str) -> None:
        self.stats.bytes_in += len(data)
        try:
            self._on_data(data, peer)
        except Exception:  # a consumer bug must not kill the transport
            log.exception("on_data handler failed for %s", self.spec.url)

    def _peer_event(self, cb: OnPeer | None, peer: str) -> None:
        if cb is not None:
            try:
                cb(peer)
            except Exception:
                log.exception("peer callback failed for %s", self.spec.url)


class _StreamProtocol(asyncio.Protocol):
    def __init__(self, owner: "_StreamOwner", peer_hint: str = "") -> None:
        self.owner = owner
        self.transport: asyncio.Transport | None = None
        self.peer = peer_hint

    def connection_made(self, transport) -> None:
        self.transport = transport
        try:
            pn = transport.get_extra_info("peername")
            if pn:
                self.peer = f"{pn[0]}:{pn[1]}"
        except Exception:
            pass
        self.owner._stream_up(self)

    def data_received(self, data: bytes) -> None:
        self.owner._deliver(data, self.peer)

    def connection_lost(self, exc) -> None:
        self.owner._stream_down(self)


class _StreamOwner(Endpoint):
    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self._streams: list[_StreamProtocol] = []

    @property
    def peer_count(self) -> int:
        return len(self._streams)

    def _stream_up(self, proto: _StreamProtocol) -> None:
        self._streams.append(proto)
        self.stats.connects += 1
        self._peer_event(self._on_connect, proto.peer)

    def _stream_down(self, proto: _StreamProtocol) -> None:
        if proto in self._streams:
            self._streams.remove(proto)
            self.stats.disconnects += 1
            self._peer_event(self._on_disconnect, proto.peer)

    def send(self, data: bytes) -> None:
        for proto in list(self._streams):
            tr = proto.transport
            if tr is None or tr.is_closing():
                continue
            try:
                if tr.get_write_buffer_size() > MAX_WRITE_BUFFER_BYTES:
                    self.stats.dropped_sends += 1
                    continue
                tr.write(data)
                self.stats.bytes_out += len(data)
            except Exception:
                self.stats.send_errors += 1


class TcpServerEndpoint(_StreamOwner):
    """``tcpin:HOST:PORT`` — every accepted client is a peer and gets every send."""

    _server: asyncio.base_events.Server | None = None

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._server = await loop.create_server(
            lambda: _StreamProtocol(self), self.spec.host, self.spec.port, reuse_address=True)

    @property
    def local_port(self) -> int:
        if self._server and self._server.sockets:
            return self._server.sockets[0].getsockname()[1]
        return self.spec.port

    async def close(self) -> None:
        self._closed = True
        if self._server is not None:
            self._server.close()
        for proto in list(self._streams):
            if proto.transport is not None:
                proto.transport.close()
        if self._server is not None:
            try:
                await asyncio.wait_for(self._server.wait_closed(), 2.0)
            except (asyncio.TimeoutError, Exception):
                pass


def _os_error_text(exc: OSError) -> str:
    """``connection refused``, ``timed out``, ... : the reason an operator can act on."""
    if isinstance(exc, ConnectionRefusedError):
        return "connection refused (nothing listens there)"
    if isinstance(exc, TimeoutError):
        return "connect timed out"
    return exc.strerror.lower() if exc.strerror else str(exc) or type(exc).__name__


class TcpClientEndpoint(_StreamOwner):
    """``tcp:HOST:PORT`` — connects, and reconnects with exponential backoff (wall time)."""

    def __init__(self, *a, reconnect: bool = True, backoff_min_s: float = 0.2,
                 backoff_max_s: float = 5.0, **kw) -> None:
        super().__init__(*a, **kw)
        self._reconnect = reconnect
        self._backoff = (backoff_min_s, backoff_max_s)
        self._task: asyncio.Task | None = None
        self._lost = asyncio.Event()

    async def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name=f"mavlink {self.spec.url}")

    def _stream_down(self, proto: _StreamProtocol) -> None:
        super()._stream_down(proto)
        self._lost.set()

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        delay = self._backoff[0]
        while not self._closed:
            try:
                self._lost.clear()
                await loop.create_connection(lambda: _StreamProtocol(self, self.spec.url),
                                             self.spec.host, self.spec.port)
                self.last_error = None
                delay = self._backoff[0]
                await self._lost.wait()
            except asyncio.CancelledError:
                raise
            except OSError as exc:
                self.last_error = _os_error_text(exc)
                log.debug("connect %s failed: %s", self.spec.url, exc)
            if not self._reconnect or self._closed:
                return
            await asyncio.sleep(delay)
            delay = min(delay * 2.0, self._backoff[1])

    async def close(self) -> None:
        self._closed = True
        for proto in list(self._streams):
            if proto.transport is not None:
                proto.transport.close()
        await cancel_and_wait([self._task])


class _DatagramProtocol(asyncio.DatagramProtocol):
    def __init__(self, owner: "UdpEndpoint") -> None:
        self.owner = owner

    def datagram_received(self, data: bytes, addr) -> None:
        self.owner._datagram(data, addr)

    def error_received(self, exc) -> None:  # e.g. ICMP port unreachable on udpout
        self.owner.stats.send_errors += 1


class UdpEndpoint(Endpoint):
    """``udpin`` (listen; reply to recent peers) and ``udpout`` (send to one address)."""

    def __init__(self, *a, clock: Callable[[], float] = time.monotonic, **kw) -> None:
        super().__init__(*a, **kw)
        self._transport: asyncio.DatagramTransport | None = None
        self._peers: dict[tuple, float] = {}
        self._clock = clock

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        if self.spec.kind == "udpin":
            tr, _ = await loop.create_datagram_endpoint(
                lambda: _DatagramProtocol(self), local_addr=(self.spec.host, self.spec.port))
        else:
            tr, _ = await loop.create_datagram_endpoint(
                lambda: _DatagramProtocol(self), remote_addr=(self.spec.host, self.spec.port))
            self._peers[(self.spec.host, self.spec.port)] = float("inf")
        self._transport = tr

    @property
    def local_port(self) -> int:
        if self._transport is not None:
            return self._transport.get_extra_info("sockname")[1]
        return self.spec.port

    @property
    def peer_count(self) -> int:
        now = self._clock()
        return sum(1 for t in self._peers.values() if now - t < UDP_PEER_TIMEOUT_S)

    def _datagram(self, data: bytes, addr) -> None:
        key = (addr[0], addr[1])
        if self.spec.kind == "udpin":
            if key not in self._peers:
                self.stats.connects += 1
                self._peer_event(self._on_connect, f"{addr[0]}:{addr[1]}")
            self._peers[key] = self._clock()
        self._deliver(data, f"{addr[0]}:{addr[1]}")

    def send(self, data: bytes) -> None:
        tr = self._transport
        if tr is None or tr.is_closing():
            self.stats.send_errors += 1
            return
        try:
            if self.spec.kind == "udpout":
                tr.sendto(data)
                self.stats.bytes_out += len(data)
                return
            now = self._clock()
            for key, seen in list(self._peers.items()):
                if now - seen >= UDP_PEER_TIMEOUT_S:
                    del self._peers[key]
                    self.stats.disconnects += 1
                    continue
                tr.sendto(data, key)
                self.stats.bytes_out += len(data)
        except Exception:
            self.stats.send_errors += 1

    async def close(self) -> None:
        self._closed = True
        if self._transport is not None:
            self._transport.close()


class SerialEndpoint(Endpoint):
    """Serial device, raw 8N1, non-blocking via the loop's reader/writer callbacks (POSIX only)."""

    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self._fd: int | None = None
        self._out = bytearray()

    async def start(self) -> None:
        import termios  # POSIX only; imported here so the module loads everywhere

        fd = os.open(self.spec.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            attrs = termios.tcgetattr(fd)
            speed = getattr(termios, f"B{self.spec.baud}", None)
            if speed is None:
                raise ValueError(f"unsupported baud rate {self.spec.baud}")
            # raw mode: cfmakeraw equivalent
            attrs[0] = 0                                   # iflag
            attrs[1] = 0                                   # oflag
            attrs[2] = termios.CS8 | termios.CREAD | termios.CLOCAL  # cflag
            attrs[3] = 0                                   # lflag
            attrs[4] = speed
            attrs[5] = speed
            attrs[6][termios.VMIN] = 0
            attrs[6][termios.VTIME] = 0
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except Exception:
            os.close(fd)
            raise
        self._fd = fd
        asyncio.get_running_loop().add_reader(fd, self._readable)
        self.stats.connects += 1
        self._peer_event(self._on_connect, self.spec.device)

    @property
    def peer_count(self) -> int:
        return 1 if self._fd is not None else 0

    def _readable(self) -> None:
        try:
            data = os.read(self._fd, 4096)
        except BlockingIOError:
            return
        except OSError:
            self.stats.disconnects += 1
            asyncio.get_running_loop().remove_reader(self._fd)
            return
        if data:
            self._deliver(data, self.spec.device)

    def _writable(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            n = os.write(self._fd, self._out)
            del self._out[:n]
            self.stats.bytes_out += n
        except BlockingIOError:
            return
        except OSError:
            self.stats.send_errors += 1
            self._out.clear()
        if not self._out:
            loop.remove_writer(self._fd)

    def send(self, data: bytes) -> None:
        if self._fd is None:
            self.stats.send_errors += 1
            return
        if len(self._out) > MAX_WRITE_BUFFER_BYTES:
            self.stats.dropped_sends += 1
            return
        was_empty = not self._out
        self._out += data
        if was_empty:
            try:
                asyncio.get_running_loop().add_writer(self._fd, self._writable)
            except Exception:
                self.stats.send_errors += 1

    async def close(self) -> None:
        self._closed = True
        if self._fd is not None:
            loop = asyncio.get_running_loop()
            loop.remove_reader(self._fd)
            loop.remove_writer(self._fd)
            os.close(self._fd)
            self._fd = None


async def open_endpoint(spec_or_url: Union[str, EndpointSpec], on_data: OnData, *,
                        on_connect: OnPeer | None = None, on_disconnect: OnPeer | None = None,
                        reconnect: bool = True) -> Endpoint:
    """Open a MAVLink byte link.  Listening endpoints are bound when this returns; a ``tcp:`` client
    connects (and reconnects) in the background, so this returns even if the peer is not up yet."""
    spec = parse_url(spec_or_url) if isinstance(spec_or_url, str) else spec_or_url
    kw = dict(on_connect=on_connect, on_disconnect=on_disconnect)
    ep: Endpoint
    if spec.kind == "tcpin":
        ep = TcpServerEndpoint(spec, on_data, **kw)
    elif spec.kind == "tcp":
        ep = TcpClientEndpoint(spec, on_data, reconnect=reconnect, **kw)
    elif spec.kind in ("udpin", "udpout"):
        ep = UdpEndpoint(spec, on_data, **kw)
    elif spec.kind == "serial":
        ep = SerialEndpoint(spec, on_data, **kw)
    else:  # pragma: no cover - parse_url guards this
        raise ValueError(f"unsupported endpoint kind {spec.kind!r}")
    await ep.start()
    return ep


__all__ = ["EndpointSpec", "Endpoint", "parse_url", "open_endpoint", "UDP_PEER_TIMEOUT_S"]
