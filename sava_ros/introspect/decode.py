"""Decode a message from its serialized CDR bytes and its type name, with the schemas bags are written with.

The same checked-in schemas (``msg_schemas/``) and the same decoder as ``sava bag`` (mcap_ros2), so a
message echoed from the live graph and the same message read from its bag are identical objects.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mcap.records import Schema as McapSchema
from mcap_ros2.decoder import DecoderFactory

from sava_ros.bag.errors import BagSchemaError
from sava_ros.bag.metadata import SERIALIZATION_FORMAT
from sava_ros.bag.msgdefs import checked_in_types, load_schema
from sava_ros.errors import GraphError


def supported_types() -> list[str]:
    """Message types the tools can decode (those the project ships a schema for)."""
    return checked_in_types()


class MessageDecoder:
    """``decoder(type_name, data)`` -> the decoded message (attributes as in the ROS message)."""

    def __init__(self) -> None:
        self._factory = DecoderFactory()
        self._decoders: dict[str, Callable[[bytes], Any]] = {}

    def require(self, type_name: str) -> None:
        """Raise the GraphError that names the supported types unless ``type_name`` is one of them."""
        self._decoder(type_name)

    def _decoder(self, type_name: str) -> Callable[[bytes], Any]:
        decoder = self._decoders.get(type_name)
        if decoder is None:
            try:
                schema = load_schema(type_name)
            except BagSchemaError as err:
                raise GraphError(
                    f"sava cannot decode {type_name}: it ships schemas for {', '.join(supported_types())} only"
                ) from err
            got = self._factory.decoder_for(
                SERIALIZATION_FORMAT,
                McapSchema(
                    id=len(self._decoders) + 1, name=schema.type, encoding=schema.encoding, data=schema.text.encode()
                ),
            )
            if got is None:  # pragma: no cover - every checked-in schema is ros2msg
                raise GraphError(f"no decoder for {type_name}")
            decoder = self._decoders[type_name] = got
        return decoder

    def __call__(self, type_name: str, data: bytes) -> Any:
        return self._decoder(type_name)(bytes(data))
