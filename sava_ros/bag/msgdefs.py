"""Message definitions: the ``ros2msg`` schema text and the RIHS01 type hash of each message type.

Two sources, one format:

- the *installed* interface packages (``<prefix>/share/<pkg>/msg/<Type>.msg`` and ``.json``), found
  the way ament_index does (``AMENT_PREFIX_PATH``, else this interpreter's prefix, which is where the
  Jazzy PyPI wheels put them); used only by ``scripts/gen_msg_schemas.py`` and the drift test;
- the *checked-in* copies in ``msg_schemas/`` that the bag writer uses, so writing and reading need
  no ROS install.

The full text is built exactly as rosbag2's ``LocalMessageDefinitionSource::get_full_text`` does on
Jazzy (rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp): the root
``.msg`` file, then for each dependency not yet emitted, in sorted order and depth first, ``"\\n"``,
a line of 80 ``=``, a line ``MSG: <type as written in the field>`` and that type's file text.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from sava_ros.bag.errors import BagSchemaError

#: Where the checked-in schemas live (repository root / msg_schemas).
SCHEMA_DIR = Path(__file__).resolve().parents[2] / "msg_schemas"
INDEX_FILE = "index.json"
SCHEMA_ENCODING = "ros2msg"
DELIMITER = "=" * 80 + "\n"

# The same patterns rosbag2 uses: a type name "pkg/Type" or "pkg/msg/Type", and the first token of a
# field line ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), which is the field's type.
_TYPENAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
    }
)
_MAX_DEPTH = 50


@dataclass(frozen=True)
class MsgSchema:
    """One message type as a bag stores it: MCAP schema name/encoding/data and the channel's type hash."""

    type: str  # "pkg/msg/Type"
    text: str  # full ros2msg text with dependencies
    type_hash: str  # "RIHS01_<64 hex>"
    encoding: str = SCHEMA_ENCODING


def split_type(type_name: str) -> tuple[str, str]:
    """``"pkg/msg/Type"`` or ``"pkg/Type"`` -> ``("pkg", "Type")``."""
    match = _TYPENAME.match(type_name)
    if match is None:
        raise BagSchemaError(f"message type {type_name!r} is not of the form 'pkg/msg/Type'; use the full ROS 2 name")
    return match.group(1), match.group(2)


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text, as written (``pkg/Type``), sorted like rosbag2."""
    deps: set[str] = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVES:
            continue
        deps.add(name if "/" in name else f"{package}/{name}")
    return sorted(deps)


def full_text(root_type: str, read_msg: Callable[[str, str], str]) -> str:
    """The rosbag2 full definition text of ``root_type``; ``read_msg(pkg, Type)`` returns a ``.msg`` file."""
    seen: set[str] = set()

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise BagSchemaError(f"definition of {root_type} nests deeper than {_MAX_DEPTH} levels")
        package, name = split_type(type_name)
        text = read_msg(package, name)
        for dep in msg_dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                text += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return text

    return append(root_type, _MAX_DEPTH)


# --- installed definitions -------------------------------------------------------------------------


def ament_prefixes() -> list[Path]:
    """Install prefixes to search, as ament_index does; this interpreter's prefix if the env is unset."""
    env = os.environ.get("AMENT_PREFIX_PATH", "")
    return [Path(p) for p in env.split(os.pathsep) if p] or [Path(sys.prefix)]


def share_dir(package: str, *, prefixes: Iterable[Path] | None = None) -> Path:
    """``<prefix>/share/<package>`` of the first prefix whose ament resource index lists the package."""
    searched = list(prefixes) if prefixes is not None else ament_prefixes()
    for prefix in searched:
        if (prefix / "share" / "ament_index" / "resource_index" / "packages" / package).is_file():
            return prefix / "share" / package
    raise BagSchemaError(
        f"interface package {package!r} is not installed under {', '.join(map(str, searched))}; "
        "install its wheel or set AMENT_PREFIX_PATH"
    )


def installed_msg_text(package: str, name: str, *, prefixes: Iterable[Path] | None = None) -> str:
    """Text of an installed ``.msg`` file, read as bytes-exact UTF-8 (no newline translation)."""
    path = share_dir(package, prefixes=prefixes) / "msg" / f"{name}.msg"
    try:
        return path.read_bytes().decode("utf-8")
    except OSError as err:
        raise BagSchemaError(f"no definition {path} for {package}/msg/{name}: {err}") from err


def installed_type_hash(type_name: str, *, prefixes: Iterable[Path] | None = None) -> str:
    """RIHS01 hash of ``type_name`` from the ``.json`` type description rosidl installs next to the .msg."""
    package, name = split_type(type_name)
    path = share_dir(package, prefixes=prefixes) / "msg" / f"{name}.json"
    canonical = f"{package}/msg/{name}"
    try:
        hashes = json.loads(path.read_text(encoding="utf-8"))["type_hashes"]
        return next(h["hash_string"] for h in hashes if h["type_name"] == canonical)
    except (OSError, ValueError, KeyError, StopIteration) as err:
        raise BagSchemaError(f"no type hash for {canonical} in {path}: {err!r}") from err


def installed_schema(type_name: str, *, prefixes: Iterable[Path] | None = None) -> MsgSchema:
    """The schema of ``type_name`` built from the installed interface packages."""
    package, name = split_type(type_name)

    def read(pkg: str, msg: str) -> str:
        return installed_msg_text(pkg, msg, prefixes=prefixes)

    return MsgSchema(
        type=f"{package}/msg/{name}",
        text=full_text(type_name, read),
        type_hash=installed_type_hash(type_name, prefixes=prefixes),
    )


# --- checked-in definitions ------------------------------------------------------------------------


def schema_file(type_name: str) -> str:
    """Path of a type's full text inside ``msg_schemas/``, relative: ``pkg/msg/Type.msg``."""
    package, name = split_type(type_name)
    return f"{package}/msg/{name}.msg"


def write_schemas(schemas: Iterable[MsgSchema], *, directory: Path = SCHEMA_DIR) -> list[Path]:
    """Write the checked-in copies (full texts and ``index.json``); returns the files written."""
    index: dict[str, dict[str, str]] = {}
    written: list[Path] = []
    for schema in sorted(schemas, key=lambda s: s.type):
        rel = schema_file(schema.type)
        path = directory / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(schema.text.encode("utf-8"))
        written.append(path)
        index[schema.type] = {"file": rel, "type_description_hash": schema.type_hash}
    index_path = directory / INDEX_FILE
    index_path.write_text(json.dumps(index, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    written.append(index_path)
    return written


_cache: dict[tuple[Path, str], MsgSchema] = {}


def checked_in_types(*, directory: Path = SCHEMA_DIR) -> list[str]:
    """Every type name ``msg_schemas/index.json`` lists."""
    return sorted(_read_index(directory))


def _read_index(directory: Path) -> dict[str, dict[str, str]]:
    path = directory / INDEX_FILE
    try:
        index: dict[str, dict[str, str]] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise BagSchemaError(
            f"cannot read the schema index {path} ({err}); regenerate it with scripts/gen_msg_schemas.py"
        ) from err
    return index


def load_schema(type_name: str, *, directory: Path = SCHEMA_DIR) -> MsgSchema:
    """The checked-in schema of ``type_name`` (``pkg/msg/Type``), cached."""
    package, name = split_type(type_name)
    canonical = f"{package}/msg/{name}"
    key = (directory, canonical)
    if key not in _cache:
        entry = _read_index(directory).get(canonical)
        if entry is None:
            raise BagSchemaError(
                f"no checked-in schema for {canonical} in {directory}; add the type to "
                "scripts/gen_msg_schemas.py and run it"
            )
        text = (directory / entry["file"]).read_bytes().decode("utf-8")
        _cache[key] = MsgSchema(type=canonical, text=text, type_hash=entry["type_description_hash"])
    return _cache[key]
