"""The fake device follows the device rules of docs/hardware.md (it is the firmware authors' reference)."""

from __future__ import annotations

import os
import select
import struct
import time
from collections.abc import Iterator

import numpy as np
import pytest

from sava_ros.estimation.sensors import SensorParams
from sava_ros.hardware import protocol as P
from sava_ros.hardware.fake_device import FakeDevice, FakeDeviceThread, open_pty

BOUND = 5.0  # s, upper bound of every wait


class Host:
    """Raw frames to and from the fake device, on the slave side of its pty."""

    def __init__(self, port: str) -> None:
        self.fd = os.open(port, os.O_RDWR | os.O_NOCTTY)
        self.parser = P.FrameParser()
        self.seq = 0

    def send(self, msg: P.Message | None = None, *, raw: bytes = b"") -> int:
        seq = self.seq
        os.write(self.fd, raw + (P.encode(msg, seq) if msg is not None else b""))
        self.seq += 1
        return seq

    def expect(self, cls: type, where=lambda m: True) -> P.Message:
        deadline = time.monotonic() + BOUND
        while time.monotonic() < deadline:
            if select.select([self.fd], [], [], 0.05)[0]:
                for f in self.parser.feed(os.read(self.fd, 4096)):
                    m = P.decode(f)
                    if isinstance(m, cls) and where(m):
                        return m
        raise AssertionError(f"no matching {cls.__name__} within {BOUND} s")


@pytest.fixture
def host() -> Iterator[Host]:
    with FakeDeviceThread(command_timeout_ms=2000) as dev:
        h = Host(dev.port)
        try:
            yield h
        finally:
            os.close(h.fd)


def test_session_commands_and_refusals(host: Host) -> None:
    h = host
    seq = h.send(P.Command((5e-6, 1e-5)))
    assert h.expect(P.Nak, lambda m: m.seq == seq) == P.Nak(seq, P.MsgType.COMMAND, P.NakReason.NO_SESSION)
    h.send(P.HelloRequest())
    hello = h.expect(P.Hello)
    assert hello.n_valves == 2 and hello.sensor_mask == (1 << 11) - 1
    first = h.expect(P.SampleMsg)
    assert first.status & P.Status.FAILSAFE and first.cmd_seq == P.SEQ_UNKNOWN  # no command yet
    np.testing.assert_allclose(first.channels()[9:], hello.failsafe, rtol=1e-6)
    seq = h.send(P.Command((1.0, 0.0)))  # out of range: clamped, not refused
    s = h.expect(P.SampleMsg, lambda m: m.cmd_seq == seq)
    assert not s.status & P.Status.FAILSAFE
    np.testing.assert_allclose(s.channels()[9:], [hello.area_max[0], hello.area_min[1]], rtol=1e-6)
    nan_cmd = P.encode_frame(P.MsgType.COMMAND, h.seq, struct.pack("<2f", float("nan"), 1e-6))
    seq = h.send(raw=nan_cmd)
    assert h.expect(P.Nak, lambda m: m.seq == seq).reason == P.NakReason.BAD_VALUE
    seq = h.send(P.Command((5e-6,)))
    assert h.expect(P.Nak, lambda m: m.seq == seq).reason == P.NakReason.BAD_VALUE
    seq = h.send(raw=P.encode_frame(0x33, h.seq, b""))
    assert h.expect(P.Nak, lambda m: m.seq == seq).reason == P.NakReason.UNKNOWN_TYPE
    h.send(raw=b"\x00\x05garbage\x00")
    assert h.expect(P.Nak, lambda m: m.reason == P.NakReason.CORRUPT).seq == P.SEQ_UNKNOWN
    assert h.expect(P.Heartbeat, lambda m: m.rx_corrupt >= 1).rx_corrupt == 1
    seq = h.send(P.HostHeartbeat())
    assert h.expect(P.Ack, lambda m: m.seq == seq) == P.Ack(seq, P.MsgType.HOST_HEARTBEAT)
    last = h.expect(P.SampleMsg)
    np.testing.assert_allclose(last.channels()[9:], [hello.area_max[0], hello.area_min[1]], rtol=1e-6)


def test_a_new_session_starts_at_the_failsafe(host: Host) -> None:
    h = host
    h.send(P.HelloRequest())
    hello = h.expect(P.Hello)
    seq = h.send(P.Command((hello.area_max[0], hello.area_max[1])))
    h.expect(P.SampleMsg, lambda m: m.cmd_seq == seq)
    h.send(P.HelloRequest())
    again = h.expect(P.Hello)
    assert again.boot_id == hello.boot_id  # a new session, not a reboot
    s = h.expect(P.SampleMsg, lambda m: m.cmd_seq == P.SEQ_UNKNOWN)
    assert s.status & P.Status.FAILSAFE
    np.testing.assert_allclose(s.channels()[9:], hello.failsafe, rtol=1e-6)


def test_the_command_line_refuses_bad_options_in_one_line() -> None:
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "sava_ros.hardware.fake_device", "--pty", "--rate", "0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == "error: sample_rate_hz: must be >= 1, got 0"


@pytest.mark.parametrize("model", ["ideal", "rig"])
def test_the_device_samples_through_the_chosen_sensor_model(model: str) -> None:
    master, slave, _ = open_pty()
    try:
        device = FakeDevice(master, sensor_model=model)
        expected = SensorParams() if model == "rig" else SensorParams.ideal()
        assert device.sim.sensors.sensors == expected
    finally:
        os.close(master)
        os.close(slave)
