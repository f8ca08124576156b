"""Every hardware test must leave no backend reader or fake device thread behind."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

#: Threads get this long to finish after a test before it counts as a leak [s].
THREAD_EXIT_GRACE = 5.0


@pytest.fixture(autouse=True)
def no_leaked_threads() -> Iterator[None]:
    yield
    deadline = time.monotonic() + THREAD_EXIT_GRACE
    while (
        alive := [t.name for t in threading.enumerate() if t.name.startswith("sava-")]
    ) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not alive, f"threads left running: {alive}"
