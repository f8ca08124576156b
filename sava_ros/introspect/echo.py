"""``sava topic echo``: a message as ``ros2 topic echo`` prints it (YAML, ``---`` after each), or CSV rows.

CSV rows have the columns of ``sava bag export --csv`` (``t``, ``log_time_ns`` = receive time,
``publish_time_ns`` = send time, then ``<entry>.position|velocity|effort`` per JointState entry, or the
message's fields flattened with ``.`` and ``[i]``), floats written with ``repr`` (exact), so a row echoed
live and the row exported from the bag of the same run compare equal cell for cell (but the receive time).
A stream cannot know its columns in advance: they are the first message's, and a message with other
columns (a JointState with other entries, a DiagnosticArray with more statuses) prints a new header.
"""

from __future__ import annotations

import csv
import io
from typing import Any

import yaml

from sava_ros.bag.export import (
    JOINT_STATE,
    TIME_COLUMNS,
    cell,
    is_struct,
    message_columns,
    order_joint_columns,
    stamp_time_s,
)

#: ``ros2 topic echo`` ends each message with this line.
SEPARATOR = "---"


def to_plain(value: Any) -> Any:
    """A decoded message as nested dicts (fields in definition order), lists and scalars."""
    if is_struct(value):
        return {name: to_plain(getattr(value, name)) for name in type(value).__slots__}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        return [to_plain(v) for v in (value.tolist() if hasattr(value, "tolist") else value)]
    return value


class _Dumper(yaml.SafeDumper):
    """Dicts keep their field order (PyYAML sorts keys unless told, ros2 keeps message order)."""


_Dumper.add_representer(dict, lambda d, data: d.represent_mapping("tag:yaml.org,2002:map", data.items()))


def reference_yaml(plain: Any) -> str:
    """PyYAML's block-style dump of ``plain`` (what rosidl_runtime_py's message_to_yaml produces): the
    oracle of :func:`to_yaml`, which writes the same text about 20 times faster, fast enough for 1 kHz."""
    return yaml.dump(plain, Dumper=_Dumper, allow_unicode=True, width=2**31 - 1, default_flow_style=False)


_STRINGS: dict[str, str] = {}


def _scalar(value: Any) -> str:
    """One scalar as PyYAML writes it (strings quoted where a plain one would read back as another type)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value != value:
            return ".nan"
        if value in (float("inf"), float("-inf")):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value).lower()
        if "." not in text and "e" in text:  # PyYAML's represent_float: 1e-05 -> 1.0e-05
            text = text.replace("e", ".0e", 1)
        return text
    if value is None:
        return "null"
    cached = _STRINGS.get(value)
    if cached is None:
        cached = reference_yaml(value).removesuffix("\n...\n").removesuffix("\n")
        if len(_STRINGS) < 10_000:  # entry names and keys repeat in every message; free text need not stay
            _STRINGS[value] = cached
    return cached


def _emit(value: Any, indent: str, out: list[str]) -> None:
    """Lines of a mapping (or sequence) at ``indent``; the caller wrote the key or dash before it."""
    if isinstance(value, dict):
        for key, item in value.items():
            if isinstance(item, dict) and item:
                out.append(f"{indent}{key}:")
                _emit(item, indent + "  ", out)
            elif isinstance(item, list) and item:
                out.append(f"{indent}{key}:")
                _emit(item, indent, out)  # PyYAML does not indent a sequence inside a mapping
            else:
                out.append(f"{indent}{key}: {_inline(item)}")
    else:
        for item in value:
            if isinstance(item, (dict, list)) and item:
                sub: list[str] = []
                _emit(item, indent + "  ", sub)
                out.append(f"{indent}- {sub[0][len(indent) + 2 :]}")
                out.extend(sub[1:])
            else:
                out.append(f"{indent}- {_inline(item)}")


def _inline(value: Any) -> str:
    if isinstance(value, dict):
        return "{}"
    if isinstance(value, list):
        return "[]"
    return _scalar(value)


def to_yaml(msg: Any) -> str:
    """The text ``ros2 topic echo`` prints for ``msg`` (rosidl_runtime_py's message_to_yaml), with ``---``."""
    plain = to_plain(msg)
    if not isinstance(plain, (dict, list)) or not plain:
        return f"{reference_yaml(plain)}{SEPARATOR}"
    lines: list[str] = []
    _emit(plain, "", lines)
    return "\n".join(lines) + f"\n{SEPARATOR}"


class CsvRows:
    """CSV lines of one topic's messages: a header before the first row and whenever the columns change."""

    def __init__(self, type_name: str) -> None:
        self.type_name = type_name
        self.columns: list[str] | None = None

    def _message_columns(self, msg: Any) -> dict[str, Any]:
        return dict(message_columns(msg, self.type_name))

    def text(self, msg: Any, *, log_time_ns: int, publish_time_ns: int) -> str:
        """The CSV text for one message (no final newline): its row, after a header when the columns are new."""
        values = self._message_columns(msg)
        names = list(values)
        if self.type_name == JOINT_STATE:
            names = order_joint_columns(names)
        out: list[list[str]] = []
        if names != self.columns:
            self.columns = names
            out.append(TIME_COLUMNS + names)
        row = [repr(stamp_time_s(msg, log_time_ns)), str(log_time_ns), str(publish_time_ns)]
        out.append(row + [cell(values[c]) for c in names])
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows(out)
        return buf.getvalue().removesuffix("\n")
