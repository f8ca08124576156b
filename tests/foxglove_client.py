"""A minimal Foxglove WebSocket protocol client, written from the protocol spec (ws-protocol ``docs/spec.md``)
so the tests check the server against the protocol, not against the SDK's own helpers.

What it speaks: the handshake with subprotocol ``foxglove.websocket.v1`` (the spec's name; foxglove-sdk
0.30 names the same protocol ``foxglove.sdk.v1`` and accepts only that, so both are offered and the server
picks one), the JSON text ops ``serverInfo`` and ``advertise`` / ``unadvertise`` from the server,
``subscribe`` / ``unsubscribe`` from the client, and the binary Message Data frame: opcode ``0x01``,
``uint32`` subscription id, ``uint64`` log time [ns], payload (little-endian). Payloads are decoded with
the advertised ``ros2msg`` schema text by mcap_ros2's dynamic decoder, as any Foxglove client decodes
``cdr`` channels.
"""

from __future__ import annotations

import json
import socket
import struct
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
OP_MESSAGE_DATA = 0x01
_MESSAGE_HEADER = struct.Struct("<BIQ")  # opcode, subscription id, log time ns


@dataclass(frozen=True)
class AdvertisedChannel:
    """One channel of an ``advertise`` op."""

    id: int
    topic: str
    encoding: str
    schema_name: str
    schema_encoding: str
    schema: str


@dataclass(frozen=True)
class MessageData:
    """One binary Message Data frame."""

    subscription_id: int
    log_time_ns: int
    payload: bytes


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (for a server the caller starts next)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def parse_message_data(frame: bytes) -> MessageData | None:
    """A Message Data frame, or None for another binary opcode (time, service response, ...)."""
    if len(frame) < _MESSAGE_HEADER.size or frame[0] != OP_MESSAGE_DATA:
        return None
    _op, sub, log_time = _MESSAGE_HEADER.unpack_from(frame)
    return MessageData(sub, log_time, bytes(frame[_MESSAGE_HEADER.size :]))


@dataclass
class FoxgloveClient:
    """A connected client; build it with :meth:`open`."""

    ws: ClientConnection
    server_info: dict[str, Any]
    channels: dict[str, AdvertisedChannel] = field(default_factory=dict)  # by topic
    subscriptions: dict[int, str] = field(default_factory=dict)  # subscription id -> topic
    received: dict[str, list[MessageData]] = field(default_factory=dict)  # per topic (when ``keep``)
    counts: dict[str, int] = field(default_factory=dict)  # messages received per topic
    keep: bool = True  # False: count the messages only (a long benchmark run)

    @classmethod
    def open(
        cls, url: str, *, timeout: float = 60.0, receive_buffer: int | None = None, retry_s: float = 0.1, **kw: Any
    ) -> FoxgloveClient:
        """Connect to ``url`` (``ws://host:port``), retrying until ``timeout`` while the server starts; a
        ``receive_buffer`` [bytes] shrinks the socket's receive buffer (a client that reads slowly fills it
        at once). Reads the ``serverInfo`` op."""
        host, port = url.removeprefix("ws://").rsplit(":", 1)
        deadline = time.monotonic() + timeout
        while True:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            if receive_buffer is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
            try:
                sock.connect((host, int(port)))
                break
            except OSError:
                sock.close()
                if time.monotonic() > deadline:
                    raise
                time.sleep(retry_s)
        conn = connect(url, sock=sock, subprotocols=list(SUBPROTOCOLS), open_timeout=timeout, **kw)  # type: ignore[arg-type]
        ws = conn.__enter__()  # the connection itself, kept open beyond a with block; close() closes it
        assert ws.subprotocol in SUBPROTOCOLS, ws.subprotocol
        info = json.loads(ws.recv(timeout=timeout))
        assert info["op"] == "serverInfo", info
        return cls(ws, info)

    def close(self) -> None:
        self.ws.close()

    # ------------------------------------------------------------------------------------ reading

    def _handle(self, frame: str | bytes) -> MessageData | None:
        if isinstance(frame, str):
            op = json.loads(frame)
            if op["op"] == "advertise":
                for ch in op["channels"]:
                    self.channels[ch["topic"]] = AdvertisedChannel(
                        ch["id"], ch["topic"], ch["encoding"], ch["schemaName"], ch["schemaEncoding"], ch["schema"]
                    )
            elif op["op"] == "unadvertise":
                gone = set(op["channelIds"])
                self.channels = {t: c for t, c in self.channels.items() if c.id not in gone}
            return None
        msg = parse_message_data(frame)
        if msg is not None and msg.subscription_id in self.subscriptions:
            topic = self.subscriptions[msg.subscription_id]
            self.counts[topic] = self.counts.get(topic, 0) + 1
            if self.keep:
                self.received.setdefault(topic, []).append(msg)
        return msg

    def poll(self, timeout: float) -> bool:
        """Read one frame (False when none came within ``timeout`` or the server closed)."""
        try:
            self._handle(self.ws.recv(timeout=timeout))
        except (TimeoutError, ConnectionClosed):
            return False
        return True

    def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            self.poll(max(0.0, min(0.2, deadline - time.monotonic())))
        return predicate()

    def read_until_closed(self, stop: Callable[[], bool] = lambda: False, idle_s: float = 60.0) -> None:
        """Read every frame until the server closes the connection, or, in a pause of the stream, ``stop()`` is
        true or nothing came for ``idle_s``."""
        idle_since = time.monotonic()
        while True:
            try:
                self._handle(self.ws.recv(timeout=0.5))
                idle_since = time.monotonic()
            except ConnectionClosed:
                return
            except TimeoutError:
                if stop() or time.monotonic() - idle_since > idle_s:
                    return

    # -------------------------------------------------------------------------------- subscribing

    def subscribe(self, topics: Iterable[str], *, timeout: float = 30.0) -> None:
        """Subscribe ``topics`` once they are advertised (AssertionError naming those that are not)."""
        wanted = list(topics)
        self.wait_for(lambda: all(t in self.channels for t in wanted), timeout)
        missing = [t for t in wanted if t not in self.channels]
        assert not missing, f"not advertised: {missing}; advertised: {sorted(self.channels)}"
        subs = []
        for topic in wanted:
            sub_id = len(self.subscriptions) + 1
            self.subscriptions[sub_id] = topic
            subs.append({"id": sub_id, "channelId": self.channels[topic].id})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    # -------------------------------------------------------------------------------- decoding

    def decoder(self, topic: str) -> Callable[[bytes], Any]:
        """A decoder of ``topic``'s payloads built from its advertised schema (``cdr`` + ``ros2msg`` only)."""
        from mcap.records import Schema
        from mcap_ros2.decoder import DecoderFactory

        ch = self.channels[topic]
        assert (ch.encoding, ch.schema_encoding) == ("cdr", "ros2msg"), ch
        schema = Schema(id=ch.id, name=ch.schema_name, encoding=ch.schema_encoding, data=ch.schema.encode())
        decode = DecoderFactory().decoder_for(ch.encoding, schema)
        assert decode is not None
        return decode
