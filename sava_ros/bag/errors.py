"""Errors of the bag package.

Every class derives from :class:`sava_ros.errors.BagError` (so from ``SavaError`` and ``OSError``) and
from the built-in a caller would expect, and every message says what was wrong and what to do.
"""

from __future__ import annotations

from sava_ros.errors import BagError


class BagNotFoundError(BagError, FileNotFoundError):
    """The path does not exist, or a file the bag lists is missing."""


class NotABagError(BagError):
    """The path exists but is neither a rosbag2 directory nor an MCAP file."""


class BagTruncatedError(BagError):
    """A file ends early: the writer was killed or the copy is incomplete. The part before is readable."""


class BagCorruptError(BagError):
    """A record fails its CRC, its framing or its decompression, or metadata.yaml cannot be parsed."""


class BagSchemaError(BagError, LookupError):
    """A message type has no checked-in schema, or a schema cannot be parsed or decoded with."""


class BagWriteError(BagError):
    """A write was refused: unknown topic, writer closed, output exists, or the disk write failed."""
