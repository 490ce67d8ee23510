"""canrig's bus hub: python-can-remote's wire protocol, relayed by one thread.

python-can-remote's :class:`can_remote.RemoteServer` gives every websocket client a python-can
``virtual`` bus connection and two threads: a frame from client A is read by A's thread, unmasked
byte by byte, deep-copied into every other connection's queue, picked up by B's sending thread
and written to B. On the real-time path every frame pays that twice (SYNC out, feedback back),
with two thread wake-ups and the GIL handed over each time (``canrig hops`` measures it).

:class:`Hub` speaks the same protocol to the same clients (``can.Bus(interface="remote",
channel="ws://127.0.0.1:PORT/")``, ``python -m can.logger -i remote ...``): the HTTP upgrade, the
``bus_request``/``bus_response`` exchange, binary (``can.binary+json.v1``) and JSON
(``can.json.v1``) messages, ping, close. One thread waits on every socket with ``epoll``
(:mod:`selectors`); a frame read from one client is written to every other client in the same
pass, re-stamped with the hub's ``time.time()`` as python-can-remote's virtual bus does. Sockets
are non-blocking with a per-client output buffer, so a client that stops reading never stalls the
others; ``TCP_NODELAY`` is set on every connection. Periodic send tasks (``periodic_start``) are
answered with an error event: canrig never uses them, python-can-remote's server has them.

Why not a library: no maintained websocket server library is a dependency here, and this one
carries exactly what the protocol needs (about 200 lines); python-can-remote's own client is still
what both nodes use.
"""

from __future__ import annotations

import base64
import hashlib
import json
import selectors
import socket
import struct
import time
from collections.abc import Callable
from typing import Any

from canrig.runtime.hops import HopLog, TickCounter

__all__ = ["HUB_HOPS", "Hub"]

_GUID = b"258EAFA5-E914-47DA-95CA-C5AB0DC85B11"
_BIN = struct.Struct(">dIBB")  # python-can-remote: timestamp, arbitration id, DLC, flags
_TS = struct.Struct(">d")
_TEXT, _BINARY, _CLOSE, _PING, _PONG = 0x1, 0x2, 0x8, 0x9, 0xA
_EXTENDED, _REMOTE, _ERROR, _FD, _BRS, _ESI = 0x1, 0x2, 0x4, 0x8, 0x10, 0x20

#: The hub's hops (``canrig hops``): a tick's SYNC in and out, its feedback frame in and out.
HUB_HOPS = ("sync_in", "sync_out", "fb_in", "fb_out")


def _frame(opcode: int, payload: bytes) -> bytes:
    """An unmasked websocket frame (server to client)."""
    n = len(payload)
    if n <= 125:
        head = bytes((0x80 | opcode, n))
    elif n <= 0xFFFF:
        head = bytes((0x80 | opcode, 126)) + n.to_bytes(2, "big")
    else:
        head = bytes((0x80 | opcode, 127)) + n.to_bytes(8, "big")
    return head + payload


def _unmask(data: bytes, mask: bytes) -> bytes:
    n = len(data)
    if not n:
        return b""
    key = (mask * (n // 4 + 1))[:n]
    return (int.from_bytes(data, "little") ^ int.from_bytes(key, "little")).to_bytes(n, "little")


class _Client:
    __slots__ = ("binary", "buf", "out", "peer", "sock", "state")

    def __init__(self, sock: socket.socket, peer: str) -> None:
        self.sock = sock
        self.peer = peer
        self.buf = bytearray()
        self.out = bytearray()
        self.state = "http"  # -> "ws" (upgraded, no bus request yet) -> "bus"
        self.binary = True


class Hub:
    """Relay CAN frames between python-can-remote clients.

    :param host: address to listen on (``127.0.0.1``: this machine only).
    :param port: TCP port (0: a free one, see :attr:`port`).
    :param hops: mark each tick's SYNC and feedback frame passing (``canrig hops``).
    :param sync_id: the SYNC's identifier; *feedback_ids*: the feedback frames' (for *hops*).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        hops: HopLog | None = None,
        sync_id: int = 0x080,
        feedback_ids: frozenset[int] = frozenset(),
    ) -> None:
        self.listener = socket.create_server((host, port))
        self.listener.setblocking(False)
        self.port: int = self.listener.getsockname()[1]
        self.sel = selectors.DefaultSelector()
        self.sel.register(self.listener, selectors.EVENT_READ, None)
        self.clients: dict[socket.socket, _Client] = {}
        self.hops = hops
        self._sync_id, self._fb_ids = sync_id, feedback_ids
        self._ticks = TickCounter()
        self.channel_info = f"canrig bus hub on {host}:{self.port}"
        #: Frames relayed (each counted once, however many clients got it).
        self.frames = 0

    @property
    def url(self) -> str:
        return f"ws://127.0.0.1:{self.port}/"

    # -- the loop ---------------------------------------------------------------------------
    def serve(self, should_stop: Callable[[], bool], poll_s: float = 0.2) -> None:
        """Relay until *should_stop()* says so, then close every connection."""
        sel = self.sel
        try:
            while not should_stop():
                for key, events in sel.select(poll_s):
                    if key.data is None:
                        self._accept()
                        continue
                    client: _Client = key.data
                    if events & selectors.EVENT_WRITE:
                        self._flush(client)
                    if events & selectors.EVENT_READ:
                        self._read(client)
        finally:
            for client in list(self.clients.values()):
                self._drop(client)
            sel.unregister(self.listener)
            self.listener.close()
            sel.close()

    def _accept(self) -> None:
        try:
            sock, addr = self.listener.accept()
        except BlockingIOError:
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        client = _Client(sock, f"{addr[0]}:{addr[1]}")
        self.clients[sock] = client
        self.sel.register(sock, selectors.EVENT_READ, client)

    def _drop(self, client: _Client) -> None:
        if self.clients.pop(client.sock, None) is None:
            return
        self.sel.unregister(client.sock)
        client.sock.close()

    def _read(self, client: _Client) -> None:
        try:
            data = client.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        t_in = time.perf_counter()
        if not data:
            self._drop(client)
            return
        client.buf += data
        if client.state == "http":
            self._handshake(client)
        if client.state != "http":
            self._frames(client, t_in)

    # -- HTTP upgrade -----------------------------------------------------------------------
    def _handshake(self, client: _Client) -> None:
        end = client.buf.find(b"\r\n\r\n")
        if end < 0:
            if len(client.buf) > 16384:
                self._drop(client)
            return
        head = bytes(client.buf[:end]).decode("latin-1").split("\r\n")
        del client.buf[: end + 4]
        headers = {}
        for line in head[1:]:
            name, _, value = line.partition(":")
            headers[name.strip().lower()] = value.strip()
        key = headers.get("sec-websocket-key")
        if headers.get("upgrade", "").lower() != "websocket" or not key:
            self._send(client, b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
            self._drop(client)
            return
        offered = [p.strip() for p in headers.get("sec-websocket-protocol", "can.json.v1").split(",")]
        client.binary = "can.binary+json.v1" in offered
        accept = base64.b64encode(hashlib.sha1(key.encode("ascii") + _GUID).digest()).decode()
        proto = "can.binary+json.v1" if client.binary else "can.json.v1"
        self._send(
            client,
            (
                "HTTP/1.1 101 Switching Protocols\r\nUpgrade: WebSocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Accept: {accept}\r\nSec-WebSocket-Protocol: {proto}\r\n\r\n"
            ).encode("ascii"),
        )
        client.state = "ws"

    # -- websocket frames -------------------------------------------------------------------
    def _frames(self, client: _Client, t_in: float) -> None:
        buf = client.buf
        while len(buf) >= 2:
            b1, b2 = buf[0], buf[1]
            n, pos = b2 & 0x7F, 2
            if n == 126:
                if len(buf) < 4:
                    return
                n, pos = int.from_bytes(buf[2:4], "big"), 4
            elif n == 127:
                if len(buf) < 10:
                    return
                n, pos = int.from_bytes(buf[2:10], "big"), 10
            masked = b2 & 0x80
            end = pos + (4 if masked else 0) + n
            if len(buf) < end:
                return
            payload = bytes(buf[end - n : end])
            if masked:
                payload = _unmask(payload, bytes(buf[pos : pos + 4]))
            del buf[:end]
            if not b1 & 0x80 or (b1 & 0x0F) == 0:  # fragmented messages: python-can-remote never sends them
                self._drop(client)
                return
            self._on_frame(client, b1 & 0x0F, payload, t_in)
            if client.sock not in self.clients:
                return

    def _on_frame(self, client: _Client, opcode: int, payload: bytes, t_in: float) -> None:
        if opcode == _BINARY:
            if client.state == "bus" and payload[:1] == b"\x01" and len(payload) >= 15:
                self._relay(client, payload, t_in)
        elif opcode == _TEXT:
            self._on_event(client, payload, t_in)
        elif opcode == _PING:
            self._send(client, _frame(_PONG, payload))
        elif opcode == _CLOSE:
            self._send(client, _frame(_CLOSE, payload[:2]))
            self._drop(client)

    def _event(self, client: _Client, kind: str, payload: Any) -> None:
        self._send(client, _frame(_TEXT, json.dumps({"type": kind, "payload": payload}).encode()))

    def _on_event(self, client: _Client, payload: bytes, t_in: float) -> None:
        try:
            event = json.loads(payload)
            kind = event["type"]
        except (ValueError, KeyError, TypeError):
            self._event(client, "error", "not a python-can-remote event")
            return
        if kind == "bus_request":
            client.state = "bus"
            self._event(client, "bus_response", {"channel_info": self.channel_info})
        elif kind == "message" and client.state == "bus":
            m = event.get("payload", {})
            flags = (
                (_EXTENDED if m.get("is_extended_id", True) else 0)
                | (_REMOTE if m.get("is_remote_frame") else 0)
                | (_ERROR if m.get("is_error_frame") else 0)
                | (_FD if m.get("is_fd") else 0)
                | (_BRS if m.get("bitrate_switch") else 0)
                | (_ESI if m.get("error_state_indicator") else 0)
            )
            data = bytes(m.get("data", []))
            dlc = int(m.get("dlc", len(data)))
            self._relay(client, b"\x01" + _BIN.pack(0.0, int(m.get("arbitration_id", 0)), dlc, flags) + data, t_in)
        elif kind in ("periodic_start", "periodic_stop"):
            self._event(client, "error", "periodic send tasks are not supported by canrig's bus hub")

    # -- relaying ---------------------------------------------------------------------------
    def _relay(self, sender: _Client, payload: bytes, t_in: float) -> None:
        """Send binary message *payload* (type byte, header, data) to every other client."""
        now = time.time()
        body = b"\x01" + _TS.pack(now) + payload[9:]
        binary = _frame(_BINARY, body)
        text: bytes | None = None
        for client in list(self.clients.values()):
            if client is sender or client.state != "bus":
                continue
            if client.binary:
                self._send(client, binary)
            else:
                if text is None:
                    text = _frame(_TEXT, self._as_json(body))
                self._send(client, text)
        self.frames += 1
        if self.hops is not None:
            _ts, arb, _dlc, flags = _BIN.unpack_from(body, 1)
            if not flags & _EXTENDED:
                if arb == self._sync_id and len(body) > 15:
                    tick = self._ticks.on_sync(body[15])
                    self.hops.mark(0, tick, t_in)
                    self.hops.mark(1, tick)
                elif arb in self._fb_ids:
                    self.hops.mark(2, self._ticks.tick, t_in)
                    self.hops.mark(3, self._ticks.tick)

    @staticmethod
    def _as_json(body: bytes) -> bytes:
        ts, arb, dlc, flags = _BIN.unpack_from(body, 1)
        msg: dict[str, Any] = {
            "timestamp": ts,
            "arbitration_id": arb,
            "is_extended_id": bool(flags & _EXTENDED),
            "is_remote_frame": bool(flags & _REMOTE),
            "is_error_frame": bool(flags & _ERROR),
            "dlc": dlc,
            "data": list(body[15:]),
        }
        if flags & _FD:
            msg.update(is_fd=True, bitrate_switch=bool(flags & _BRS), error_state_indicator=bool(flags & _ESI))
        return json.dumps({"type": "message", "payload": msg}).encode()

    def _send(self, client: _Client, data: bytes) -> None:
        if client.out:
            client.out += data
            return
        try:
            n = client.sock.send(data)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError:
            self._drop(client)
            return
        if n < len(data):
            client.out += data[n:]
            self.sel.modify(client.sock, selectors.EVENT_READ | selectors.EVENT_WRITE, client)

    def _flush(self, client: _Client) -> None:
        try:
            n = client.sock.send(client.out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop(client)
            return
        del client.out[:n]
        if not client.out:
            self.sel.modify(client.sock, selectors.EVENT_READ, client)
