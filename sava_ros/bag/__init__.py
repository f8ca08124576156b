"""rosbag2-compatible bags (Jazzy, MCAP storage) without rosbag2 or rclpy.

Write with :class:`BagWriter`, read with :func:`open_bag`, describe with :func:`info` /
:func:`format_info`, export with :func:`export_csv`, and rebuild an unfinished recording with
:func:`repair`. docs/bags.md describes the format and the rosbag2 sources it follows.
"""

from sava_ros.bag.errors import (
    BagCorruptError,
    BagNotFoundError,
    BagSchemaError,
    BagTruncatedError,
    BagWriteError,
    NotABagError,
)
from sava_ros.bag.export import export_csv
from sava_ros.bag.info import BagInfo, format_info, info
from sava_ros.bag.msgdefs import MsgSchema, load_schema
from sava_ros.bag.reader import Bag, BagMessage, BagProblem, TopicInfo, open_bag
from sava_ros.bag.repair import RepairReport, repair
from sava_ros.bag.writer import BagWriter

__all__ = [
    "Bag",
    "BagCorruptError",
    "BagInfo",
    "BagMessage",
    "BagNotFoundError",
    "BagProblem",
    "BagSchemaError",
    "BagTruncatedError",
    "BagWriteError",
    "BagWriter",
    "MsgSchema",
    "NotABagError",
    "RepairReport",
    "TopicInfo",
    "export_csv",
    "format_info",
    "info",
    "load_schema",
    "open_bag",
    "repair",
]
