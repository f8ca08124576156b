"""``sava-foxglove``: serves the graph's topics live to the Foxglove app over the Foxglove WebSocket protocol.

A node of its own on the node runtime, so a viewer never shares a loop with the control nodes: it
subscribes each served contract topic raw, with the recorder's QoS (the topic's own, with a deep reader
queue), and hands every message's CDR bytes, undecoded, to a ``foxglove-sdk`` channel advertised with the
``ros2msg`` schema a bag stores (``msg_schemas/``), log time = receive time as in a bag. The SDK's server
sends to each subscribed client from its own threads through a bounded per-client queue (``backlog``): a
client that reads slower than the graph publishes loses the oldest queued messages, and one whose control
queue fills is disconnected; ``Channel.log`` never waits for a client, so neither this loop nor, through it,
the graph does. Runs until SIGINT / SIGTERM (``sava graph --foxglove`` stops it after the run).
"""

from __future__ import annotations

from typing import Any

import foxglove
from foxglove.websocket import Client, ServerListener

from sava_ros.bag.msgdefs import load_schema
from sava_ros.contract import TOPICS_BY_NAME, Topic, recorder_qos
from sava_ros.errors import GraphError
from sava_ros.graph.runner import check_port_free
from sava_ros.nodes.runtime import LoopNode, main_for
from sava_ros.runconfig import FoxgloveRunConfig, node_parameter_classes

#: The channels' message encoding: the CDR bytes the middleware delivers, as a rosbag2 MCAP stores them.
MESSAGE_ENCODING = "cdr"


class _Clients(ServerListener):
    """Counts connected clients' subscriptions (called from the SDK's threads; plain int updates)."""

    def __init__(self) -> None:
        self.subscribed = 0  # subscriptions now
        self.subscriptions = 0  # subscriptions ever made

    def on_subscribe(self, client: Client, channel: foxglove.websocket.ChannelView) -> None:
        self.subscribed += 1
        self.subscriptions += 1

    def on_unsubscribe(self, client: Client, channel: foxglove.websocket.ChannelView) -> None:
        self.subscribed -= 1


class FoxgloveNode(LoopNode):
    """The ``sava-foxglove`` node (see the module doc)."""

    #: The dataclasses its ROS parameters are generated from (``--help`` lists them).
    PARAMETERS = node_parameter_classes()["sava_foxglove"]

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_foxglove")
        _, self.cfg = self.configure(FoxgloveRunConfig, plant=False)
        self.fg_context = foxglove.Context()
        self.watch = _Clients()
        self.server: Any = None
        check_port_free(self.cfg.host, self.cfg.port)  # the clear reason, before anything is set up
        self.channels: dict[str, foxglove.Channel] = {}
        for name in self.cfg.served_topics:
            topic = TOPICS_BY_NAME[name]
            self.channels[name] = channel = channel_for(topic, self.fg_context)
            log = channel.base.log  # the bytes path of Channel.log without its per-message type checks

            def forward(data: bytes, info: dict[str, int], log: Any = log) -> None:
                log(data, info["received_timestamp"], None)

            self.add_input(topic, forward, qos=recorder_qos(topic.qos))
        # the channels exist before the server: a client's first advertisement lists them all (a channel
        # added while a client subscribes can be refused by the SDK as unknown)
        self.server = start_server(self.cfg, self.fg_context, self.watch)
        self.url = self.cfg.url(self.server.port)
        self.get_logger().info(f"Foxglove WebSocket server at {self.url}: {len(self.channels)} topics")

    def report(self) -> dict[str, Any]:
        return {
            "url": self.url,
            "topics": list(self.channels),
            "subscriptions": self.watch.subscriptions,
            "subscribed_at_end": self.watch.subscribed,
        }

    def release(self) -> None:
        """Stop the server (its clients see the connection close); later calls do nothing."""
        if self.server is not None:
            self.server.stop()
            self.server = None


def channel_for(topic: Topic, context: foxglove.Context) -> foxglove.Channel:
    """The Foxglove channel of a contract topic: CDR messages with the ``ros2msg`` schema a bag stores."""
    schema = load_schema(topic.type)
    return foxglove.Channel(
        topic.name,
        schema=foxglove.Schema(name=schema.type, encoding=schema.encoding, data=schema.text.encode()),
        message_encoding=MESSAGE_ENCODING,
        context=context,
    )


def start_server(cfg: FoxgloveRunConfig, context: foxglove.Context, listener: ServerListener) -> Any:
    """The SDK's WebSocket server on ``cfg.host:cfg.port``; a GraphError (one line, exit 2) when the address
    cannot be bound (the port is in use, the host is not an address of this machine)."""
    try:  # the SDK's own error: a port taken since check_port_free
        return foxglove.start_server(
            name="sava_ros",
            host=cfg.host,
            port=cfg.port,
            context=context,
            server_listener=listener,
            message_backlog_size=cfg.backlog,
        )
    except RuntimeError as err:
        raise GraphError(f"cannot serve Foxglove on {cfg.host}:{cfg.port}: {err}; choose another port") from err


main = main_for(FoxgloveNode)

if __name__ == "__main__":
    main()
