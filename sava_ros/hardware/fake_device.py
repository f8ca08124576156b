"""A fake rig that speaks the serial protocol on a pseudo-terminal, with the faults real rigs have.

It runs the core's plant (through :class:`~sava_ros.hardware.sim_backend.SimBackend`) so its samples
are physical, and it is the reference of the device side of ``docs/hardware.md``: session on HELLO_REQ,
commands clamped to its valve range, its own command watchdog to the fail-safe opening, HEARTBEAT every
100 ms, NAK for refused frames. Fault modes (``--mode``):

- ``normal``; ``late``: answers HELLO_REQ only after ``late_delay`` s;
- ``corrupt``: every ``corrupt_every``-th frame it sends has one bit flipped;
- ``reset``: after ``reset_after`` samples it reboots (new boot id, sequence and clock from 0, HELLO);
- ``silent``: after ``silent_after`` samples it sends nothing more;
- ``wrong-version``: it speaks protocol major version PROTOCOL_MAJOR + 1.

``sensor_model="rig"`` puts the samples through the default sensor model of
:mod:`sava_ros.estimation.sensors` (noise, bias, LVDT steps, latency); ``"ideal"`` sends exact channels.

Run ``python -m sava_ros.hardware.fake_device --pty`` to get a port path on stdout for ``SerialBackend``.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import random
import select
import signal
import sys
import threading
import time
import tty
from enum import StrEnum

import numpy as np

from sava_ros.errors import ParameterError, SavaError
from sava_ros.files import quote
from sava_ros.hardware import protocol as P
from sava_ros.hardware.base import CHANNELS
from sava_ros.hardware.errors import ProtocolError
from sava_ros.hardware.sim_backend import SimBackend
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams

HEARTBEAT_PERIOD = 0.1  # s, the protocol's minimum heartbeat rate
ALL_CHANNELS = (1 << len(CHANNELS)) - 1


class FaultMode(StrEnum):
    NORMAL = "normal"
    LATE = "late"
    CORRUPT = "corrupt"
    RESET = "reset"
    SILENT = "silent"
    WRONG_VERSION = "wrong-version"


class FakeDevice:
    """The device side on file descriptor ``fd`` (the pty master). :meth:`serve` runs until ``stop`` is set.

    ``sample_rate_hz`` must divide the plant's control rate: each sample period advances the plant
    ``control_rate / sample_rate`` steps with the held valve areas, so plant time follows wall time.
    """

    def __init__(
        self,
        fd: int,
        *,
        mode: FaultMode | str = FaultMode.NORMAL,
        params: PlantParams | None = None,
        road: str = "swell",
        road_duration: float = 60.0,
        sample_rate_hz: int = 200,
        command_timeout_ms: int = 100,
        late_delay: float = 0.5,
        corrupt_every: int = 10,
        reset_after: int = 50,
        silent_after: int = 50,
        sensor_mask: int = ALL_CHANNELS,
        device_id: int = 0x5A7A0001,
        seed: int = 0,
        sensor_model: str = "ideal",
    ) -> None:
        for name, value, low in (
            ("sample_rate_hz", sample_rate_hz, 1),
            ("command_timeout_ms", command_timeout_ms, 1),
            ("corrupt_every", corrupt_every, 1),
            ("reset_after", reset_after, 1),
            ("silent_after", silent_after, 0),
        ):
            if not value >= low:
                raise ParameterError(name, f"must be >= {low}, got {quote(value)}")
        self.fd = fd
        self.mode = FaultMode(mode)
        self.params = PlantParams() if params is None else params
        self.road = road
        self.road_duration = road_duration  # random roads are flat after their record
        self.sample_rate_hz = sample_rate_hz
        self.steps_per_sample = max(1, round(self.params.integration.control_rate_hz / sample_rate_hz))
        self.command_timeout_ms = command_timeout_ms
        self.late_delay = late_delay
        self.corrupt_every = corrupt_every
        self.reset_after = reset_after
        self.silent_after = silent_after
        self.sensor_mask = sensor_mask
        self.device_id = device_id
        self.major = P.PROTOCOL_MAJOR + (self.mode is FaultMode.WRONG_VERSION)
        lim = hyd.area_limits(self.params)
        self.area_min, self.area_max = lim[:, 0], lim[:, 1]
        self.failsafe = np.asarray(hyd.passive_areas(self.params))
        self._rng = random.Random(seed)
        self._seed = seed
        self.sensor_model = sensor_model
        self._has_reset = False
        self.frames_sent = 0
        self.tx_dropped = 0
        self._boot()

    def _boot(self) -> None:
        self.boot_id = self._rng.getrandbits(32)
        self.t0 = time.monotonic()
        self.seq = 0
        self.session = False
        self.areas = self.failsafe.copy()
        self.last_cmd: float | None = None
        self.last_cmd_seq = P.SEQ_UNKNOWN
        self.samples_sent = 0
        self.parser = P.FrameParser()
        self._hello_due: float | None = None
        self.sim = SimBackend(
            self.params, road=self.road, seed=self._seed, duration=self.road_duration, sensor_model=self.sensor_model
        )
        self.sim.open()
        self._send(self._hello())  # announce the boot

    # ---------------------------------------------------------------------------------------- output

    def _t_us(self) -> int:
        return int((time.monotonic() - self.t0) * 1e6)

    def _hello(self) -> P.Hello:
        return P.Hello(
            device_id=self.device_id,
            boot_id=self.boot_id,
            firmware=(0, 9, 0),
            sensor_mask=self.sensor_mask,
            sample_rate_hz=self.sample_rate_hz,
            command_timeout_ms=self.command_timeout_ms,
            area_min=tuple(self.area_min),
            area_max=tuple(self.area_max),
            failsafe=tuple(self.failsafe),
            major=self.major,
        )

    def _status(self) -> int:
        return int(P.Status.FAILSAFE) if self._in_failsafe() else 0

    def _in_failsafe(self) -> bool:
        return self.last_cmd is None or time.monotonic() - self.last_cmd > self.command_timeout_ms / 1000

    def _send(self, msg: P.Message) -> None:
        if self.mode is FaultMode.SILENT and self.samples_sent >= self.silent_after:
            return
        data = bytearray(P.encode(msg, self.seq))
        self.seq = (self.seq + 1) % P.SEQ_MODULO
        self.frames_sent += 1
        if self.mode is FaultMode.CORRUPT and self.frames_sent % self.corrupt_every == 0:
            k = self._rng.randrange(1, len(data) - 1)  # inside the frame, not a delimiter
            bit = 1 << self._rng.randrange(8)
            if data[k] == bit:  # the flip would make a 0x00, i.e. a new delimiter: flip another bit
                bit = 0x02 if bit == 0x01 else 0x01
            data[k] ^= bit
        try:
            os.write(self.fd, bytes(data))
        except BlockingIOError:
            self.tx_dropped += 1  # nobody reads the other side: a UART just transmits into the void
        except OSError as err:
            if err.errno != errno.EIO:  # EIO: the slave side is not open
                raise

    # ----------------------------------------------------------------------------------------- input

    def _handle(self, frame: P.Frame) -> None:
        try:
            msg = P.decode(frame)
        except ProtocolError as err:
            reason = {"type": P.NakReason.UNKNOWN_TYPE, "value": P.NakReason.BAD_VALUE}.get(
                err.reason, P.NakReason.BAD_LENGTH
            )
            self._send(P.Nak(frame.seq, frame.type, reason))
            return
        if isinstance(msg, P.HelloRequest):
            if msg.major != self.major:
                self._send(P.Nak(frame.seq, frame.type, P.NakReason.VERSION))
                self._send(self._hello())
                return
            if self.mode is FaultMode.LATE:
                if self._hello_due is None and not self.session:  # repeated requests do not postpone it
                    self._hello_due = time.monotonic() + self.late_delay
            else:
                self._open_session()
        elif isinstance(msg, P.Command):
            if not self.session:
                self._send(P.Nak(frame.seq, frame.type, P.NakReason.NO_SESSION))
            elif len(msg.areas) != len(self.failsafe):
                self._send(P.Nak(frame.seq, frame.type, P.NakReason.BAD_VALUE))
            else:
                self.areas = np.clip(msg.areas, self.area_min, self.area_max)
                self.last_cmd, self.last_cmd_seq = time.monotonic(), frame.seq
        elif isinstance(msg, P.HostHeartbeat):
            self._send(P.Ack(frame.seq, frame.type))
        else:
            self._send(P.Nak(frame.seq, frame.type, P.NakReason.UNKNOWN_TYPE))

    def _open_session(self) -> None:
        """A (new) session starts at the fail-safe opening: a command of an older session is void."""
        self.session = True
        self.last_cmd, self.last_cmd_seq = None, P.SEQ_UNKNOWN
        self._send(self._hello())

    # ------------------------------------------------------------------------------------------ loop

    def _tick(self) -> None:
        if self._hello_due is not None and time.monotonic() >= self._hello_due:
            self._hello_due = None
            self._open_session()
        if not self.session:
            return
        areas = self.failsafe if self._in_failsafe() else self.areas  # the device's own watchdog
        for _ in range(self.steps_per_sample):
            self.sim.write_areas(areas, 0.0)
        last = None
        while (s := self.sim.read_sample(0.0)) is not None:
            last = s  # the sim queues one sample per step; the device sends the newest once per period
        self._send(
            P.SampleMsg.from_channels(
                self.sim.channels() if last is None else last.channels(),
                t_us=self._t_us(),
                cmd_seq=self.last_cmd_seq,
                status=self._status(),
                mask=self.sensor_mask,
            )
        )
        self.samples_sent += 1
        if self.mode is FaultMode.RESET and not self._has_reset and self.samples_sent >= self.reset_after:
            self._has_reset = True
            self._boot()

    def serve(self, stop: threading.Event) -> None:
        """Sample at ``sample_rate_hz`` and answer the host until ``stop`` is set."""
        period = 1.0 / self.sample_rate_hz
        next_tick = next_beat = time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            ready, _, _ = select.select([self.fd], [], [], max(0.0, min(next_tick, next_beat) - now))
            if ready:
                try:
                    data = os.read(self.fd, 4096)
                except OSError as err:
                    if err.errno != errno.EIO:
                        raise
                    data = b""  # no host on the slave side yet
                    time.sleep(period)
                corrupt = self.parser.counters.corrupt_total
                for frame in self.parser.feed(data):
                    self._handle(frame)
                if self.parser.counters.corrupt_total > corrupt:
                    self._send(P.Nak(P.SEQ_UNKNOWN, 0, P.NakReason.CORRUPT))
            now = time.monotonic()
            if now >= next_beat:
                next_beat = now + HEARTBEAT_PERIOD
                if self.session:
                    self._send(
                        P.Heartbeat(self._t_us(), self._status(), min(self.parser.counters.corrupt_total, 0xFFFF))
                    )
            if now >= next_tick:
                self._tick()
                next_tick = max(next_tick + period, now)


def open_pty() -> tuple[int, int, str]:
    """(master fd, slave fd, slave path) of a new raw pseudo-terminal; the master is non-blocking.

    Raw mode matters: a cooked tty would echo the host's frames back and mangle bytes (CR/LF, ^C).
    Keep the slave fd open so the master does not see a hang-up between host connections.
    """
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)


class FakeDeviceThread:
    """A FakeDevice on its own pty in a daemon thread (for tests); ``with`` starts and stops it."""

    def __init__(self, **options: object) -> None:
        self.master, self.slave, self.port = open_pty()
        self.device = FakeDevice(self.master, **options)  # type: ignore[arg-type]
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self.device.serve, args=(self._stop,), daemon=True, name="sava-fake-device"
        )

    def __enter__(self) -> FakeDeviceThread:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m sava_ros.hardware.fake_device",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal; print its path")
    ap.add_argument("--mode", choices=[m.value for m in FaultMode], default="normal")
    ap.add_argument("--rate", type=int, default=200, help="sample rate [Hz] (divides the control rate)")
    ap.add_argument("--command-timeout-ms", type=int, default=100, help="the device's command watchdog")
    ap.add_argument("--late-delay", type=float, default=0.5, help="late mode: HELLO delay [s]")
    ap.add_argument("--corrupt-every", type=int, default=10, help="corrupt mode: every N-th frame")
    ap.add_argument("--reset-after", type=int, default=50, help="reset mode: samples before the reset")
    ap.add_argument("--silent-after", type=int, default=50, help="silent mode: samples before silence")
    ap.add_argument("--road", default="swell", help="road spec of the simulated plant")
    ap.add_argument("--road-duration", type=float, default=60.0, help="record length of random roads [s]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--sensor-model",
        choices=["ideal", "rig"],
        default="ideal",
        help="rig: noise, bias, latency (docs/estimation.md)",
    )
    args = ap.parse_args(argv)
    master, slave, path = open_pty()
    try:
        device = FakeDevice(
            master,
            mode=args.mode,
            road=args.road,
            road_duration=args.road_duration,
            sample_rate_hz=args.rate,
            command_timeout_ms=args.command_timeout_ms,
            late_delay=args.late_delay,
            corrupt_every=args.corrupt_every,
            reset_after=args.reset_after,
            silent_after=args.silent_after,
            seed=args.seed,
            sensor_model=args.sensor_model,
        )
    except SavaError as err:
        os.close(master)
        os.close(slave)
        print(f"error: {err}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(path, flush=True)
    try:
        device.serve(stop)
    finally:
        os.close(master)
        os.close(slave)
    return 0


if __name__ == "__main__":
    sys.exit(main())
