"""Progress for long work, shown only when a person watches: the one helper every long command uses.

A bar (or a live status line) goes to stderr when stderr is a terminal and stays silent when it is not (a
log file, a pipe, CI), so the output of a script is the same with or without it. ``enabled`` forces it
either way (``--no-progress`` passes False; tests pass True). tqdm draws it; it is imported when a bar is
actually shown, so a command that never shows one does not pay for it.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import IO, Any, Protocol


class Bar(Protocol):
    """What the callers use of a tqdm bar (a disabled bar has the same methods, doing nothing)."""

    n: float

    def update(self, n: float = 1) -> object: ...

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None: ...

    def refresh(self) -> None: ...

    def close(self) -> None: ...


class _Silent:
    """The bar when nobody watches: every call does nothing."""

    n: float = 0.0

    def update(self, n: float = 1) -> None:
        self.n += n

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass


def interactive(stream: IO[str] | None = None) -> bool:
    """Whether ``stream`` (default stderr) is a terminal someone is watching."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or closed
        return False


def progress_bar(
    total: float | None,
    *,
    desc: str,
    unit: str,
    enabled: bool | None = None,
    file: IO[str] | None = None,
    **options: Any,
) -> Bar:
    """A tqdm bar on ``file`` (default stderr) when it is a terminal or ``enabled`` is True; otherwise a
    silent bar. ``total`` None: a counter without an end (e.g. wall seconds of a run of unknown speed)."""
    file = sys.stderr if file is None else file
    if not (interactive(file) if enabled is None else enabled):
        return _Silent()
    from tqdm import tqdm

    bar: Bar = tqdm(total=total, desc=desc, unit=unit, file=file, leave=False, **options)
    return bar


def echo(line: str, bar: Bar, *, file: IO[str] | None = None) -> None:
    """Print ``line`` on ``file`` (default stderr) above a live bar instead of through it."""
    file = sys.stderr if file is None else file
    if isinstance(bar, _Silent):
        print(line, file=file, flush=True)
        return
    from tqdm import tqdm

    tqdm.write(line, file=file)


class WallClockStatus:
    """A live line of the wall time a run has taken, for work that reports nothing while it goes (a graph
    run: its nodes are other processes, and its start-up takes an unknown share of the time, so a counter
    with ``postfix`` saying what to expect, not a bar). Updated by a daemon thread every ``interval``
    seconds; a context manager."""

    def __init__(
        self,
        *,
        desc: str,
        postfix: str = "",
        enabled: bool | None = None,
        file: IO[str] | None = None,
        interval: float = 0.25,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        fmt = "{desc}: {n:.1f} s wall"
        if postfix:
            fmt += " " + postfix.replace("{", "{{").replace("}", "}}")
        self.bar = progress_bar(None, desc=desc, unit="s", enabled=enabled, file=file, bar_format=fmt)
        self._interval = interval
        self._clock = clock
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._start = clock()

    def tick(self) -> None:
        """Move the line to the wall time elapsed since the start."""
        elapsed = self._clock() - self._start
        if elapsed > self.bar.n:
            self.bar.update(elapsed - self.bar.n)
            self.bar.refresh()  # tick() runs every `interval`: no need for tqdm's own rate limit

    def _run(self) -> None:
        while not self._stop.wait(self._interval):
            self.tick()

    def __enter__(self) -> WallClockStatus:
        self._start = self._clock()
        if not isinstance(self.bar, _Silent):
            self._thread = threading.Thread(target=self._run, name="progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self.bar.close()
