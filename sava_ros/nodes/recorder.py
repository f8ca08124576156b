"""``sava-recorder``: records the graph's traffic into a rosbag2-compatible MCAP bag (``sava_ros.bag``).

Raw (serialized) inputs on the node runtime: nothing is decoded on the hot path; the bytes go to the
writer with log time = receive time and publish time = send time, both from the middleware. The loop
takes every message waiting on each topic per wake-up, so a burst costs one wait. The contract's topics
are subscribed at start (so the first message is not lost); other topics of a known type are picked up by
discovery when they match ``regex`` (or when no topic list is given). SIGINT / SIGTERM: the recorder keeps
taking until its inputs are idle (``DRAIN_IDLE_S``), then closes the bag with its summary, index and
metadata.yaml.

Once a second it publishes its state on /diagnostics (``sava/recorder``): messages recorded, the bag's
size on disk, and ``backlog_ms``, the longest a message waited between its arrival at the recorder's
reader and its write during that second (a recorder falling behind shows there before anything is lost).
"""

from __future__ import annotations

import re
import sys
import time
from typing import Any

from sava_ros.bag import BagWriter
from sava_ros.bag.errors import BagSchemaError, BagWriteError
from sava_ros.contract import ALL_TOPICS, DIAGNOSTICS, RUN_INFO_KEY, TOPICS_BY_NAME, QosSpec, recorder_qos
from sava_ros.nodes.messages import diagnostics
from sava_ros.nodes.runtime import LoopNode, main_for, message_class
from sava_ros.runconfig import RecorderRunConfig, node_parameter_classes


class RecorderNode(LoopNode):
    """The ``sava-recorder`` node (see the module doc)."""

    #: The dataclasses its ROS parameters are generated from (``--help`` lists them).
    PARAMETERS = node_parameter_classes()["sava_recorder"]

    drains_on_stop = True

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("sava_recorder")
        _, self.cfg = self.configure(RecorderRunConfig, plant=False)

        mb = self.cfg.split_size_mb
        self.writer = BagWriter(
            self.cfg.path,
            compression=self.cfg.compression,
            split_size_bytes=int(mb * 2**20) if mb > 0 else None,
            split_duration_s=self.cfg.split_duration_s or None,
            custom_data={RUN_INFO_KEY: self.cfg.run_info} if self.cfg.run_info else None,
        )
        self._exclude = re.compile(self.cfg.exclude) if self.cfg.exclude else None
        self._regex = re.compile(self.cfg.regex) if self.cfg.regex else None
        self.counts: dict[str, int] = {}
        self.total = 0
        self.write_failed: BagWriteError | None = None
        self._closed = False
        wanted = self.cfg.topics or tuple(t.name for t in ALL_TOPICS)
        for name in wanted:
            topic = TOPICS_BY_NAME.get(name)
            if topic is not None:
                self._record(name, topic.type, topic.qos)
        self._discover_all = not self.cfg.topics
        self.every(self.cfg.discovery_period, self._discover)
        self._lag_ns = 0  # longest arrival-to-write wait since the last diagnostics
        self.diag_pub = self.add_publisher(DIAGNOSTICS)
        self.every(1.0, self._publish_diagnostics)
        self.get_logger().info(f"recording {len(self.counts)} topics to {self.cfg.path}")

    def _record(self, name: str, type_name: str, qos: QosSpec) -> None:
        if name in self.counts or (self._exclude and self._exclude.search(name)):
            return
        try:
            self.writer.add_topic(name, type_name, qos)
            cls = message_class(type_name)
        except (BagSchemaError, ImportError, AttributeError, ValueError) as err:
            self.get_logger().warn(f"not recording {name} ({type_name}): {err}")
            self.counts[name] = -1  # do not try again
            return
        self.counts[name] = 0

        def on_message(data: bytes, info: dict[str, int], topic: str = name) -> None:
            try:
                self.writer.write(
                    topic, data, log_time_ns=info["received_timestamp"], publish_time_ns=info["source_timestamp"]
                )
            except BagWriteError as err:  # disk full, file-size limit: the recording cannot go on
                self.write_failed = err
                raise BagWriteError(_describe_write_error(err, self)) from err
            self.counts[topic] += 1
            self.total += 1
            self._lag_ns = max(self._lag_ns, time.time_ns() - info["received_timestamp"])

        self.add_input(name, on_message, qos=recorder_qos(qos), msg_type=cls)

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self.counts or not types:
                continue
            if self._discover_all or (self._regex and self._regex.search(name)):
                self._record(name, types[0], QosSpec())

    def release(self) -> None:
        """Finish the bag (summary, metadata.yaml) once; later calls do nothing (``Releasable``)."""
        if self._closed:
            return
        self._closed = True
        # After a refused disk write, finishing the file would only fail again (or append a summary
        # behind a torn chunk): it stays unfinished, readable up to its last whole chunk, for repair.
        if self.write_failed is None:
            self.writer.close()
            self._log_closed()
        else:
            self.writer.abort()

    def destroy_node(self) -> None:
        try:
            self.release()
        finally:
            super().destroy_node()

    def report(self) -> dict[str, Any]:
        return {
            "recorded": {k: v for k, v in self.counts.items() if v >= 0},
            "total": self.total,
            "write_failed": str(self.write_failed) if self.write_failed else "",
        }

    def _publish_diagnostics(self) -> None:
        values = {
            "recorded": self.total,
            "bag_mb": round(self.writer.bytes_on_disk / 2**20, 3),
            "backlog_ms": round(self._lag_ns / 1e6, 3),
            "topics": sum(1 for v in self.counts.values() if v >= 0),
        }
        self._lag_ns = 0
        level, message = ("error", f"not recording: {self.write_failed}") if self.write_failed else ("ok", "recording")
        self.diag_pub.publish(diagnostics(time.time_ns(), "sava/recorder", level, message, values))

    def _log_closed(self) -> None:
        recorded = {k: v for k, v in self.counts.items() if v >= 0}
        line = f"bag {self.cfg.path} closed: {sum(recorded.values())} messages " + ", ".join(
            f"{k}={v}" for k, v in sorted(recorded.items())
        )
        if self.context.ok():
            self.get_logger().info(line)
        else:  # after Ctrl-C the logger's /rosout publisher is gone
            print(f"[INFO] [sava_recorder]: {line}", file=sys.stderr, flush=True)


def _describe_write_error(err: BagWriteError, node: RecorderNode) -> str:
    return (
        f"{err}; recording stopped after {node.total} messages; the bag is readable up to its last complete "
        f"chunk: free space (or raise the limit), then run `sava bag repair {node.cfg.path}`"
    )


main = main_for(RecorderNode)

if __name__ == "__main__":
    main()
