"""Bounded reading of the files a user hands the project: one size limit, one YAML loader.

Every file the project reads on a user's word (parameter and sweep YAML, gains, CSV roads, a bag's
metadata.yaml) goes through :func:`read_text` and, for YAML, :func:`load_yaml`: a read stops one byte past
its limit (``/dev/zero`` or a multi-GB file fails at once instead of filling memory), and YAML aliases are
refused before anything is built (an alias "billion laughs" bomb of a few hundred bytes expands to
gigabytes), with a cap on the number of nodes as well. Errors are one line and quote values through
:func:`quote`, so a message never embeds an unbounded value; :func:`one_line` bounds every line the
package prints or logs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

#: Largest configuration file (parameters, sweep spec, gains, bag metadata.yaml) [bytes]: the real ones
#: are a few KiB; a bag with thousands of files stays well below.
CONFIG_LIMIT = 4 * 2**20
#: Largest CSV road profile [bytes]: 64 MiB is ~3 million rows (300 km at 10 cm spacing), far beyond a
#: measured profile (a few MB), and reads /dev/zero in a fraction of a second.
CSV_LIMIT = 64 * 2**20
#: Most YAML events (scalars, sequence/mapping starts and ends) one configuration document may hold: a
#: parameter file has ~150, a bag's metadata.yaml ~10 per file and ~20 per topic; 50 000 parse in ~0.2 s.
YAML_EVENT_LIMIT = 50_000
#: Longest name or path quoted in a message (a hostile file or peer may send a megabyte of name).
QUOTE_LIMIT = 200
#: Longest line the package prints or logs (an error, a warning, a node's log line).
LINE_LIMIT = 1000


def shorten(text: str, limit: int = QUOTE_LIMIT) -> str:
    """``text`` cut to ``limit`` characters with a count of the rest: safe to log or print."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"


#: Control and line-breaking characters, shown escaped: a name must not start a forged line of its own.
_ESCAPES = {
    c: f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}" for c in (*range(0x20), 0x7F, 0x85, 0x2028, 0x2029) if c != 0x09
} | {0x0A: "\\n", 0x0D: "\\r"}


def one_line(text: str, limit: int = LINE_LIMIT) -> str:
    """``text`` as one bounded line: line breaks and control characters escaped, then shortened."""
    return shorten(shorten(text, limit).translate(_ESCAPES), limit)


def quote(value: object, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)``, shortened (see :func:`shorten`): a name from traffic or a file, quoted."""
    return shorten(repr(value), limit)


def _size(n: int) -> str:
    return f"{n / 2**20:g} MiB" if n >= 2**20 else f"{n} bytes"


def read_bytes(path: str | Path, *, what: str, limit: int = CONFIG_LIMIT, error: type[Exception]) -> bytes:
    """The bytes of ``path``, at most ``limit`` of them; ``error`` (one line naming ``what``) otherwise."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            data = f.read(limit + 1)
    except FileNotFoundError as err:
        raise error(f"{p}: cannot read {what}: not found; pass an existing file") from err
    except IsADirectoryError as err:
        raise error(f"{p}: cannot read {what}: it is a directory; pass a file") from err
    except OSError as err:
        raise error(f"{p}: cannot read {what}: {err.strerror or err}") from err
    if len(data) > limit:
        raise error(
            f"{p}: cannot read {what}: larger than {_size(limit)}, the limit for this file; pass the right file"
        )
    return data


def read_text(path: str | Path, *, what: str, limit: int = CONFIG_LIMIT, error: type[Exception]) -> str:
    """:func:`read_bytes` decoded as UTF-8 with universal newlines (``\\r\\n`` and ``\\r`` become ``\\n``)."""
    data = read_bytes(path, what=what, limit=limit, error=error)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(f"{path}: cannot read {what}: not UTF-8 text (byte {err.start}); pass a text file") from err
    return text.replace("\r\n", "\n").replace("\r", "\n")


class YamlRefusedError(ValueError):
    """A YAML text that is not valid, uses aliases, or holds too many nodes (the message says which); the
    loaders turn it into their own SavaError (this module imports nothing of the package)."""


def _one_line(err: BaseException) -> str:
    return shorten(" ".join(str(err).split()), 300)


def _loader() -> Any:
    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when present: ~10x faster


def load_yaml(text: str, *, events: int = YAML_EVENT_LIMIT) -> Any:
    """Parse one YAML document with aliases refused and at most ``events`` events: a :class:`YamlRefusedError`
    (one line) for anything else, including yaml's own ValueError/RecursionError on bad scalars or nesting.

    The events are scanned first (cheap, nothing is built), so a bomb is refused before it expands."""
    loader = _loader()
    try:
        for n, event in enumerate(yaml.parse(text, Loader=loader), start=1):
            if isinstance(event, yaml.AliasEvent):
                raise YamlRefusedError(
                    f"uses the YAML alias *{quote(event.anchor)[1:-1]}; aliases are not "
                    "accepted here: write the values out"
                )
            if n > events:
                raise YamlRefusedError(f"holds more than {events} YAML nodes; this is not a configuration file")
        return yaml.load(text, Loader=loader)
    except yaml.YAMLError as err:
        raise YamlRefusedError(f"is not valid YAML: {_one_line(err)}") from err
    except (ValueError, RecursionError) as err:  # a bad date, !!int or !!float scalar; nesting too deep
        if isinstance(err, YamlRefusedError):
            raise
        raise YamlRefusedError(f"is not valid YAML: {type(err).__name__}: {_one_line(err)}") from err


def read_yaml(
    path: str | Path, *, what: str, error: type[Exception], limit: int = CONFIG_LIMIT, empty: Any = None
) -> Any:
    """Read and parse a YAML file with every limit of this module; ``empty`` for an empty document."""
    text = read_text(path, what=what, limit=limit, error=error)
    try:
        data = load_yaml(text)
    except YamlRefusedError as err:
        raise error(f"{what} {Path(path)} {err}") from err
    return empty if data is None else data
