"""SerialBackend against the fake device on a pseudo-terminal, in every fault mode, and a scripted device.

Every wait is bounded (BOUND); the autouse fixture of conftest.py checks no thread is left behind.
"""

from __future__ import annotations

import os
import select
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from sava_ros.hardware import protocol as P
from sava_ros.hardware.base import Fault, FaultCode, Sample
from sava_ros.hardware.errors import DeviceResetError, DeviceTimeoutError, HardwareError, VersionMismatchError
from sava_ros.hardware.fake_device import FakeDeviceThread, open_pty
from sava_ros.hardware.serial_backend import SerialBackend

#: Upper bound of any wait in these tests [s]: generous, only there so that a bug cannot hang the suite.
BOUND = 5.0
A = np.array([5.0e-6, 1.0e-5])  # a command inside both valves' ranges
F32 = 1e-6  # relative tolerance of a float32 round trip


class Run:
    """Samples and faults gathered while driving a backend like the valve driver does."""

    def __init__(self) -> None:
        self.samples: list[Sample] = []
        self.faults: list[Fault] = []

    def codes(self) -> set[FaultCode]:
        return {f.code for f in self.faults}

    def drive(
        self, b: SerialBackend, until: Callable[[Run], bool], *, write: bool = True, areas: np.ndarray = A
    ) -> Run:
        """read -> write cycles until ``until(self)`` holds; fails after BOUND seconds."""
        deadline = time.monotonic() + BOUND
        while not until(self):
            assert time.monotonic() < deadline, f"condition not met within {BOUND} s; faults: {self.faults}"
            s = b.read_sample(0.02)
            if s is not None:
                self.samples.append(s)
            if write:
                b.write_areas(areas, time.monotonic())
            self.faults += b.faults()
        return self


#: Watchdog and silence timeouts of the tests that do not test them [s]: long, so that a loaded machine
#: cannot trip them (the tests that do test them set short ones).
CALM = 2.0


@contextmanager
def rig(mode: str = "normal", *, backend: dict | None = None, **device: object) -> Iterator[SerialBackend]:
    device = {"command_timeout_ms": round(CALM * 1000), **device}
    options = {"silence_timeout": CALM, **(backend or {})}
    with FakeDeviceThread(mode=mode, **device) as dev, SerialBackend(dev.port, **options) as b:
        yield b


def test_normal_session_streams_physical_samples_with_command_feedback() -> None:
    with rig() as b:
        assert b.device is not None and b.device.n_valves == 2 and b.device.major == P.PROTOCOL_MAJOR
        run = Run().drive(b, lambda r: len(r.samples) >= 60)
        assert 0 < b.ping(timeout=BOUND) < BOUND
        diag = b.diagnostics()
    assert run.faults == []
    last = run.samples[-1]
    np.testing.assert_allclose(last.valve_area, A, rtol=F32)  # the device applied the command
    assert last.cmd_seq is not None
    assert all(np.all(np.isfinite(s.channels())) for s in run.samples)
    t = [s.t_device_ns for s in run.samples]
    assert t == sorted(t) and len(set(s.seq for s in run.samples)) == len(run.samples)
    assert diag["session"] == "True" and diag["frames_corrupt"] == "0" and int(diag["commands"]) > 0


def test_device_watchdog_goes_to_its_failsafe_when_commands_stop() -> None:
    with rig(command_timeout_ms=50) as b:
        failsafe = np.array(b.device.failsafe)
        run = Run().drive(b, lambda r: len(r.samples) >= 10)
        run.drive(b, lambda r: FaultCode.FAILSAFE in r.codes(), write=False)
        run.drive(b, lambda r: np.allclose(r.samples[-1].valve_area, failsafe, rtol=F32), write=False)
        n = len(run.samples)
        run.drive(b, lambda r: len(r.samples) > n and np.allclose(r.samples[-1].valve_area, A, rtol=F32))


def test_corrupt_frames_are_dropped_counted_and_reported() -> None:
    with rig("corrupt", corrupt_every=5) as b:
        run = Run().drive(b, lambda r: len(r.samples) >= 60 and FaultCode.CORRUPT in r.codes())
        diag = b.diagnostics()
    assert int(diag["frames_corrupt"]) >= 5 and int(diag["bytes_discarded"]) > 0
    assert run.codes() <= {FaultCode.CORRUPT, FaultCode.SEQUENCE}


def test_reset_is_detected_and_the_session_recovers() -> None:
    with rig("reset", reset_after=30) as b:
        boot = b.device.boot_id
        run = Run().drive(b, lambda r: FaultCode.RESET in r.codes())
        n = len(run.samples)
        run.drive(b, lambda r: len(r.samples) >= n + 20 and np.allclose(r.samples[-1].valve_area, A, rtol=F32))
        assert b.device.boot_id != boot and b.diagnostics()["resets"] == "1"
    t = np.array([s.t_device_ns for s in run.samples])
    assert np.sum(np.diff(t) < 0) == 1  # the device clock restarted once
    assert [f.code for f in run.faults].count(FaultCode.RESET) == 1
    assert FaultCode.SILENCE not in run.codes()  # recovered on the device's HELLO, not by the silence path


def test_reset_can_be_made_an_error_for_the_experiment() -> None:
    with rig("reset", reset_after=20, backend={"on_reset": "raise"}) as b:
        with pytest.raises(DeviceResetError, match="reset during the run"):
            Run().drive(b, lambda r: False)
        Run().drive(b, lambda r: len(r.samples) >= 10)  # raised once; the session itself recovered


def test_silence_is_a_fault_and_read_sample_returns_none() -> None:
    with rig("silent", silent_after=20, backend={"silence_timeout": 0.2}) as b:
        run = Run().drive(b, lambda r: FaultCode.SILENCE in r.codes())
        assert len(run.samples) <= 20
        for _ in range(3):
            assert b.read_sample(0.05) is None
        b.write_areas(A, 0.0)  # the driver keeps running; the device watchdog covers the valves
        assert b.diagnostics()["silent"] == "True"


def test_late_device_is_waited_for_within_the_handshake_timeout() -> None:
    with rig("late", late_delay=0.3, backend={"handshake_timeout": 2.0}) as b:
        Run().drive(b, lambda r: len(r.samples) >= 5)


def test_handshake_timeout_is_a_clear_error() -> None:
    with FakeDeviceThread(mode="late", late_delay=3.0) as dev:
        t0 = time.monotonic()
        with pytest.raises(DeviceTimeoutError, match=r"no HELLO from .* within 0.3 s"):
            SerialBackend(dev.port, handshake_timeout=0.3).open()
        assert time.monotonic() - t0 < BOUND


def test_nobody_on_the_port_is_a_timeout() -> None:
    master, slave, path = open_pty()
    try:
        with pytest.raises(DeviceTimeoutError, match="is the device powered"):
            SerialBackend(path, handshake_timeout=0.3).open()
    finally:
        os.close(master)
        os.close(slave)


def test_wrong_version_is_a_clear_error() -> None:
    words = rf"protocol {P.PROTOCOL_MAJOR + 1}\.0, this host {P.PROTOCOL_MAJOR}\.{P.PROTOCOL_MINOR}"
    with FakeDeviceThread(mode="wrong-version") as dev, pytest.raises(VersionMismatchError, match=words):
        SerialBackend(dev.port, handshake_timeout=1.0).open()


def test_missing_port_is_a_clear_error() -> None:
    with pytest.raises(HardwareError, match="cannot open serial port '/dev/no-such-tty'"):
        SerialBackend("/dev/no-such-tty").open()
    b = SerialBackend("/dev/no-such-tty")
    with pytest.raises(HardwareError, match="not open"):
        b.write_areas(A, 0.0)


class ScriptedDevice:
    """The test plays the device on the pty master, frame by frame."""

    def __init__(self) -> None:
        self.master, self.slave, self.port = open_pty()
        self._fds: tuple[int, ...] = (self.master, self.slave)
        self.parser = P.FrameParser()
        self.seq = 0

    def send(self, *msgs: P.Message, raw: bytes = b"") -> None:
        data = raw
        for m in msgs:
            data += P.encode(m, self.seq)
            self.seq += 1
        os.write(self.master, data)

    def expect(self, cls: type) -> P.Frame:
        deadline = time.monotonic() + BOUND
        while time.monotonic() < deadline:
            if select.select([self.master], [], [], 0.05)[0]:
                for f in self.parser.feed(os.read(self.master, 4096)):
                    if isinstance(P.decode(f), cls):
                        return f
        raise AssertionError(f"no {cls.__name__} from the host within {BOUND} s")

    def close(self) -> None:
        """Idempotent: a closed fd number may already belong to someone else."""
        fds, self._fds = self._fds, ()
        for fd in fds:
            os.close(fd)


def hello(boot_id: int = 1) -> P.Hello:
    return P.Hello(
        device_id=7,
        boot_id=boot_id,
        firmware=(1, 2, 3),
        sensor_mask=0b111111,
        sample_rate_hz=100,
        command_timeout_ms=50,
        area_min=(3e-6, 6e-6),
        area_max=(9e-6, 1.8e-5),
        failsafe=(6e-6, 9e-6),
    )


def sample(t_us: int) -> P.SampleMsg:
    return P.SampleMsg.from_channels(np.arange(11.0), t_us=t_us, cmd_seq=P.SEQ_UNKNOWN, status=0, mask=0b111111)


@pytest.fixture
def scripted() -> Iterator[tuple[ScriptedDevice, SerialBackend]]:
    dev = ScriptedDevice()
    b = SerialBackend(dev.port, handshake_timeout=BOUND, silence_timeout=CALM)
    try:
        opener = threading.Thread(target=b.open, name="test-opener")
        opener.start()
        dev.expect(P.HelloRequest)
        dev.send(hello())
        opener.join(BOUND)
        assert b.device is not None
        yield dev, b
    finally:
        b.close()
        dev.close()


def test_bad_bytes_never_crash_and_each_kind_is_reported(scripted) -> None:
    dev, b = scripted
    rng = np.random.default_rng(0)
    dev.send(sample(10), raw=rng.bytes(300))
    dev.send(P.Command((1e-6, 1e-6)))  # a host message coming back: an echoing line
    os.write(dev.master, P.encode_frame(0x9F, dev.seq, b"\x01\x02"))  # unknown device message type
    dev.seq += 1
    dev.send(P.Nak(3, P.MsgType.COMMAND, P.NakReason.BAD_VALUE), P.FaultMsg(20, 0x0101, True, "valve 1 coil open"))
    dev.send(sample(30), raw=rng.bytes(1000) + b"\x00")
    run = Run().drive(
        b,
        lambda r: (
            len(r.samples) >= 2
            and {FaultCode.CORRUPT, FaultCode.PROTOCOL, FaultCode.NAK, FaultCode.DEVICE} <= r.codes()
        ),
        write=False,
    )
    assert [s.t_device_ns for s in run.samples] == [10_000, 30_000]
    np.testing.assert_array_equal(run.samples[0].channels()[:6], np.arange(6.0))
    assert np.all(np.isnan(run.samples[0].channels()[6:]))  # not in the sensor mask
    device_fault = next(f for f in run.faults if f.code is FaultCode.DEVICE)
    assert device_fault.device_code == 0x0101 and "valve 1 coil open" in device_fault.message


def test_clock_going_backwards_is_a_reset_and_a_new_handshake(scripted) -> None:
    dev, b = scripted
    dev.send(sample(5_000_000))
    Run().drive(b, lambda r: len(r.samples) == 1, write=False)
    dev.send(sample(1_000))  # a reboot whose HELLO was lost
    dev.expect(P.HelloRequest)
    run = Run().drive(b, lambda r: FaultCode.RESET in r.codes(), write=False)
    assert run.samples == [] and b.diagnostics()["session"] == "False"
    dev.send(hello(boot_id=2), sample(2_000))
    run.drive(b, lambda r: len(r.samples) == 1, write=False)
    assert [f.code for f in run.faults].count(FaultCode.RESET) == 1 and b.device.boot_id == 2


def test_port_failure_is_an_io_fault_then_an_error(scripted) -> None:
    dev, b = scripted
    dev.close()  # the device side goes away (USB unplugged)
    run = Run().drive(b, lambda r: FaultCode.IO in r.codes(), write=False)
    assert b.read_sample(0.05) is None
    with pytest.raises(HardwareError, match="failed"):
        b.write_areas(A, 0.0)
    assert run.samples == []


def test_fake_device_runs_as_a_process() -> None:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sava_ros.hardware.fake_device",
            "--pty",
            "--mode",
            "normal",
            "--command-timeout-ms",
            str(round(CALM * 1000)),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 60.0)  # first start may compile the plant
        assert ready, "the fake device printed no port"
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/")
        with SerialBackend(port, handshake_timeout=BOUND, silence_timeout=CALM) as b:
            run = Run().drive(b, lambda r: len(r.samples) >= 20)
        assert run.faults == []
    finally:
        proc.terminate()
        assert proc.wait(timeout=BOUND) == 0
        proc.stdout.close()


def test_device_limits_are_compared_with_the_host_parameters() -> None:
    from dataclasses import replace

    from sava_ros.hardware.serial_backend import device_mismatches, sample_frame_bytes
    from sava_ros.models.params import PlantParams

    params = PlantParams()
    with rig() as b:
        d = b.device
        assert device_mismatches(d, params) == []  # the fake device is built from the same parameters
        assert b.line_load(d) == pytest.approx(200 * 68 * 10 / 115200)  # > 1: a real UART needs more baud
    other = params.replace(sava_seat=replace(params.sava_seat, A_vmax=1.1 * params.sava_seat.A_vmax))
    problems = device_mismatches(d, other)
    assert any(p.startswith("valve_seat: device maximum area") for p in problems)
    assert device_mismatches(d, params, failsafe=np.array([1e-6, 1e-6]))[0].startswith("valve_seat: device fail")
    assert sample_frame_bytes((1 << 11) - 1) == 68  # docs/hardware.md's bandwidth figure


def test_unread_samples_overrun_the_queue_and_are_counted() -> None:
    with rig(backend={"max_queue": 3}) as b:
        run = Run()
        deadline = time.monotonic() + BOUND
        while FaultCode.OVERRUN not in run.codes():  # nobody reads: the device keeps sampling
            assert time.monotonic() < deadline
            run.faults += b.faults()
            time.sleep(0.02)
        diag = b.diagnostics()
        assert int(diag["overruns"]) > 0 and int(diag["samples"]) - int(diag["overruns"]) <= 3


def test_close_is_idempotent_and_the_backend_reopens() -> None:
    with FakeDeviceThread(command_timeout_ms=round(CALM * 1000)) as dev:
        b = SerialBackend(dev.port, silence_timeout=CALM)
        for _ in range(2):
            with b:
                run = Run().drive(b, lambda r: len(r.samples) >= 5)
                assert run.faults == []  # a new open is a new session, not a device reset
            b.close()
            with pytest.raises(HardwareError, match="not open"):
                b.write_areas(A, 0.0)
