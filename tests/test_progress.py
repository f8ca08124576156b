"""The shared progress helper: silent when nobody watches, a bar on a terminal or when forced."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import select
import struct
import termios

from sava_ros.progress import WallClockStatus, echo, interactive, progress_bar


def drive(stream: io.TextIOBase | io.TextIOWrapper, enabled: bool | None = None) -> None:
    # mininterval=0: every update is drawn (tqdm otherwise skips those within 0.1 s of the last)
    bar = progress_bar(10, desc="work", unit="item", enabled=enabled, file=stream, mininterval=0)  # type: ignore[arg-type]
    for _ in range(10):
        bar.update(1)
    bar.close()


def test_silent_when_not_a_terminal() -> None:
    out = io.StringIO()
    assert not interactive(out)
    drive(out)
    assert out.getvalue() == ""


def read_tty(write: object, wait: float = 5.0) -> str:
    """What ``write(tty)`` shows on a pseudo-terminal of 24 x 80 characters (a fresh pty has 0 columns)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    with os.fdopen(slave, "w") as tty:
        write(tty)  # type: ignore[operator]
        tty.flush()
    chunks: list[bytes] = []
    while select.select([master], [], [], wait if not chunks else 0.2)[0]:  # all of it, not the first read
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the terminal's other end is closed and everything was read
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    return b"".join(chunks).decode()


def test_forced_off_is_silent_even_on_a_terminal() -> None:
    def check(tty: io.TextIOWrapper) -> None:
        assert interactive(tty)
        drive(tty, enabled=False)

    assert read_tty(check, wait=0.5) == ""


def test_a_bar_on_a_pseudo_terminal() -> None:
    text = read_tty(drive)
    assert "work" in text and "10/10" in text


def test_a_bar_when_forced() -> None:
    out = io.StringIO()
    drive(out, enabled=True)
    assert "work" in out.getvalue() and "10/10" in out.getvalue()


def test_echo_prints_plainly_without_a_bar() -> None:
    out = io.StringIO()
    echo("[plant] running", progress_bar(1, desc="x", unit="s", file=out), file=out)
    assert out.getvalue() == "[plant] running\n"


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_wall_clock_status_counts_wall_seconds_and_is_silent_off_a_terminal() -> None:
    out, clock = io.StringIO(), FakeClock()
    with WallClockStatus(desc="lockstep", postfix="for 5 s simulated", file=out, clock=clock) as status:
        clock.t += 3.0
        status.tick()
        assert status.bar.n == 3.0
    assert out.getvalue() == ""
    forced = io.StringIO()
    with WallClockStatus(desc="lockstep", postfix="for 5 s simulated", enabled=True, file=forced, clock=clock) as s:
        clock.t += 3.0
        s.tick()
        clock.t += 1.5
        s.tick()
    assert "lockstep: 3.0 s wall for 5 s simulated" in forced.getvalue()
    assert "lockstep: 4.5 s wall for 5 s simulated" in forced.getvalue()
