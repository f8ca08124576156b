"""A rig behind a serial line (USB CDC, UART) speaking the protocol of :mod:`sava_ros.hardware.protocol`.

``open()`` opens the port and handshakes (HELLO_REQ -> HELLO, versions checked); a background thread
then parses every incoming byte, queues the samples and turns whatever goes wrong into a
:class:`~sava_ros.hardware.base.Fault`: corrupt frames, sequence gaps, a device reset (unsolicited
HELLO, new boot id, clock running backwards; the backend re-handshakes and carries on), silence (no
frame for ``silence_timeout``: a fault, ``read_sample`` returns None, and HELLO_REQ is repeated until the
device answers). Bad bytes never raise; only a failed port or an unusable device does, as a
:class:`~sava_ros.hardware.errors.HardwareError`.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np
import serial

from sava_ros.contract import VALVE_ENTRIES
from sava_ros.errors import CommandRejectedError
from sava_ros.hardware import protocol as P
from sava_ros.hardware.base import CHANNELS, BackendBase, Fault, FaultCode, Sample
from sava_ros.hardware.errors import (
    DeviceResetError,
    DeviceTimeoutError,
    HardwareError,
    VersionMismatchError,
)
from sava_ros.hardware.options import ResetPolicy, SerialOptions
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams

#: Faults that can come at the frame rate are reported at most once per this interval [s] (counted always).
FAULT_REPEAT_INTERVAL = 1.0
#: Faults kept when nobody calls faults() (oldest dropped first).
MAX_PENDING_FAULTS = 1000
#: Command send times kept to match the ``cmd_seq`` of samples (command round trip).
_RTT_SLOTS = 1024
#: The valves this product drives: seat and suspension.
N_VALVES = 2
#: Relative tolerance when comparing the device's float32 areas with the host's parameters.
AREA_RTOL = 1e-4


#: Bits per byte on an 8N1 UART line.
_BITS_PER_BYTE = 10


def sample_frame_bytes(sensor_mask: int) -> int:
    """Bytes on the wire of one SAMPLE with this sensor mask (delimiters included; COBS adds exactly one
    byte to a frame shorter than 254 bytes)."""
    return len(
        P.encode(P.SampleMsg.from_channels(np.ones(len(CHANNELS)), t_us=1, cmd_seq=1, status=0, mask=sensor_mask), 1)
    )


def device_mismatches(hello: P.Hello, params: PlantParams, *, failsafe: np.ndarray | None = None) -> list[str]:
    """Where the device's HELLO disagrees with the host's parameters, one sentence each (empty = agrees).

    The valve range must be the one the controller was designed for ([A_vmin, A_vmax] of each SAVA) and
    the device's own fail-safe opening should be the host guard's (``failsafe``, default the passive
    opening), or the two lines of defence would put the valves in different places.
    """
    out: list[str] = []
    lim = hyd.area_limits(params)
    fs = np.asarray(hyd.passive_areas(params) if failsafe is None else failsafe, dtype=float)
    for i, name in enumerate(VALVE_ENTRIES[: hello.n_valves]):
        for what, dev, host in (
            ("minimum area", hello.area_min[i], lim[i, 0]),
            ("maximum area", hello.area_max[i], lim[i, 1]),
            ("fail-safe area", hello.failsafe[i], fs[i]),
        ):
            if not math.isclose(dev, host, rel_tol=AREA_RTOL):
                out.append(f"{name}: device {what} {dev:.4g} m^2, host {host:.4g} m^2")
    return out


class SerialBackend(BackendBase):
    """The serial-line rig. All times in seconds; see the module doc for the fault handling. Options and
    their defaults are those of :class:`~sava_ros.hardware.options.SerialOptions` (validated there).

    ``read_timeout`` bounds how long the reader thread blocks in one read (and so how fast close() is);
    ``handshake_timeout`` how long open() waits for the HELLO; ``silence_timeout`` how long without any
    frame before a SILENCE fault; ``max_queue`` how many unread samples are kept (oldest dropped, counted
    as overruns). ``on_reset="raise"`` makes the next ``write_areas`` after a device reset raise
    :class:`DeviceResetError` (for experiments that a reset invalidates) instead of carrying on.
    """

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = SerialOptions.baudrate,
        read_timeout: float = SerialOptions.read_timeout,
        handshake_timeout: float = SerialOptions.handshake_timeout,
        silence_timeout: float = SerialOptions.silence_timeout,
        max_queue: int = SerialOptions.max_queue,
        on_reset: ResetPolicy | str = SerialOptions.on_reset,
    ) -> None:
        self.options = SerialOptions(
            port=port,
            baudrate=baudrate,
            read_timeout=read_timeout,
            handshake_timeout=handshake_timeout,
            silence_timeout=silence_timeout,
            max_queue=max_queue,
            on_reset=ResetPolicy(on_reset),
        )
        self.port = port
        self.baudrate = baudrate
        self.read_timeout = read_timeout
        self.handshake_timeout = handshake_timeout
        self.silence_timeout = silence_timeout
        self.on_reset = self.options.on_reset
        self._ser: serial.Serial | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._write_lock = threading.RLock()
        self._cond = threading.Condition()  # guards everything below that the reader thread changes
        self._samples: deque[Sample] = deque(maxlen=self.options.max_queue)
        self._faults: deque[Fault] = deque(maxlen=MAX_PENDING_FAULTS)
        self._last_fault_t: dict[FaultCode, float] = {}
        self._reset_state()

    def _reset_state(self) -> None:
        self.device: P.Hello | None = None  # the accepted HELLO of the current session
        self._hello_event = threading.Event()
        self._fatal: HardwareError | None = None  # raised by the next write_areas
        self._tx_seq = 0
        self._rx_seq: int | None = None
        self._rx_t_us: int | None = None
        self._last_rx = time.monotonic()
        self._last_hello_req = 0.0
        self._silent = False
        self._failsafe: bool | None = None
        self._rtt = np.full((_RTT_SLOTS, 2), np.nan)  # (seq, send time) per slot
        self._ping: dict[int, threading.Event] = {}
        self._boot_id: int | None = None
        self._device_id: int | None = None
        self._reset_reported = False
        self.counters = {
            "samples": 0,
            "overruns": 0,
            "seq_gaps": 0,
            "resets": 0,
            "commands": 0,
            "commands_skipped": 0,
            "naks": 0,
            "device_faults": 0,
            "protocol_errors": 0,
            "silences": 0,
        }
        self._device_rx_corrupt = 0
        self._cmd_rtt = float("nan")
        self._parser = P.FrameParser()

    # ------------------------------------------------------------------------------------- lifecycle

    def open(self) -> None:
        """Open the port and handshake; raises DeviceTimeoutError, VersionMismatchError, HardwareError."""
        if self._ser is not None:
            return
        self._reset_state()
        try:
            self._ser = serial.Serial(self.port, self.baudrate, timeout=self.read_timeout, write_timeout=1.0)
            self._ser.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as err:
            self._ser = None
            raise HardwareError(
                f"cannot open serial port {self.port!r}: {err}; check the device is "
                "plugged in, the path, and that you may use it (group dialout)"
            ) from err
        self._stop.clear()
        self._thread = threading.Thread(target=self._reader, name=f"sava-serial-{self.port}", daemon=True)
        self._thread.start()
        try:
            self._handshake()
        except HardwareError:
            self.close()
            raise

    def _handshake(self) -> None:
        deadline = time.monotonic() + self.handshake_timeout
        self._send_hello_req()
        while not self._hello_event.wait(timeout=min(0.2, max(0.0, deadline - time.monotonic()))):
            if time.monotonic() >= deadline:
                raise DeviceTimeoutError(
                    f"no HELLO from {self.port} within {self.handshake_timeout} s: is the device powered, on "
                    f"this port, at {self.baudrate} baud, and running SAVA protocol "
                    f"v{P.PROTOCOL_MAJOR} firmware? (raise handshake_timeout for slow boots)"
                )
            self._send_hello_req()  # the device may still be booting: ask again
        if self._fatal is not None:
            raise self._fatal

    def close(self) -> None:
        """Stop the reader and close the port (idempotent). The device falls back to its fail-safe
        opening by its own watchdog once commands stop."""
        self._stop.set()
        ser, self._ser = self._ser, None
        if ser is not None:
            ser.cancel_read()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if ser is not None:
            ser.close()

    # ------------------------------------------------------------------------------------ host calls

    def write_areas(self, areas: np.ndarray, t: float) -> None:
        """Send one COMMAND (seat, suspension areas [m^2]). Skipped (counted) while no session is up,
        e.g. between a device reset and its new HELLO: the device is at its fail-safe then anyway."""
        if self._ser is None:
            raise HardwareError("SerialBackend is not open; call open() or use it as a context manager")
        with self._cond:
            fatal = self._fatal
            if isinstance(fatal, DeviceResetError):
                self._fatal = None  # raised once; the session itself has recovered
            ready = self.device is not None
        if fatal is not None:
            raise fatal
        a = np.asarray(areas, dtype=float).reshape(-1)
        if a.shape != (N_VALVES,):
            raise CommandRejectedError(f"write_areas needs {N_VALVES} areas (seat, suspension), got {a.shape}")
        try:
            msg = P.Command(tuple(a))
        except ValueError as err:
            raise CommandRejectedError(f"{err}; commands must pass the CommandGuard first") from err
        if not ready:
            self.counters["commands_skipped"] += 1
            return
        seq = self._send(msg)
        if seq is not None:
            self._rtt[seq % _RTT_SLOTS] = (seq, time.monotonic())
            self.counters["commands"] += 1

    def read_sample(self, timeout: float) -> Sample | None:
        """The oldest unread sample, waiting up to ``timeout`` s; None if none came (see faults())."""
        with self._cond:
            if not self._samples:
                self._cond.wait_for(lambda: bool(self._samples) or self._stop.is_set(), timeout=timeout)
            return self._samples.popleft() if self._samples else None

    def faults(self) -> list[Fault]:
        with self._cond:
            out = list(self._faults)
            self._faults.clear()
        return out

    def ping(self, timeout: float = 1.0) -> float:
        """Round trip [s] of a HOST_HEARTBEAT to its ACK; raises DeviceTimeoutError without an answer."""
        event = threading.Event()
        t0 = time.monotonic()
        with self._write_lock:  # re-entrant: the seq registered is the one _send uses
            seq = self._tx_seq
            self._ping[seq] = event
            sent = self._send(P.HostHeartbeat())
        if sent is None or not event.wait(timeout):
            self._ping.pop(seq, None)
            raise DeviceTimeoutError(f"no ACK from {self.port} within {timeout} s")
        return time.monotonic() - t0

    def diagnostics(self) -> dict[str, str]:
        with self._cond:
            d = self.device
            out = {
                "backend": "serial",
                "port": self.port,
                "session": str(d is not None),
                "silent": str(self._silent),
                "frames_ok": str(self._parser.counters.frames),
                "frames_corrupt": str(self._parser.counters.corrupt_total),
                "bytes_discarded": str(self._parser.counters.bytes_discarded),
                "device_rx_corrupt": str(self._device_rx_corrupt),
                "device_failsafe": str(self._failsafe),
                "command_rtt_ms": f"{self._cmd_rtt * 1e3:.3f}",
                **{k: str(v) for k, v in self.counters.items()},
            }
        if d is not None:
            out |= {
                "device_id": f"{d.device_id:#010x}",
                "boot_id": f"{d.boot_id:#010x}",
                "firmware": ".".join(map(str, d.firmware)),
                "protocol": f"{d.major}.{d.minor}",
                "sample_rate_hz": str(d.sample_rate_hz),
                "line_load_percent": f"{self.line_load(d) * 100:.0f}",
                "device_command_timeout_ms": str(d.command_timeout_ms),
                "sensors": ",".join(c for k, c in enumerate(CHANNELS) if d.sensor_mask >> k & 1),
            }
        return out

    def line_load(self, hello: P.Hello) -> float:
        """Fraction of the UART's capacity the device's SAMPLE stream needs at ``baudrate`` (> 1: samples
        cannot keep up; USB CDC devices ignore the baud rate, so there it is only a hint)."""
        return hello.sample_rate_hz * sample_frame_bytes(hello.sensor_mask) * _BITS_PER_BYTE / self.baudrate

    # --------------------------------------------------------------------------------------- sending

    def _send(self, msg: P.Message) -> int | None:
        """Write one frame; returns its seq, or None (fault recorded) when the port failed."""
        ser = self._ser
        if ser is None:
            return None
        with self._write_lock:
            seq = self._tx_seq
            self._tx_seq = (seq + 1) % P.SEQ_MODULO
            try:
                ser.write(P.encode(msg, seq))
            except (serial.SerialException, OSError) as err:
                self._io_failure(err)
                return None
        return seq

    def _send_hello_req(self) -> None:
        self._last_hello_req = time.monotonic()
        self._send(P.HelloRequest())

    # --------------------------------------------------------------------------------- reader thread

    def _reader(self) -> None:
        while not self._stop.is_set():
            ser = self._ser
            if ser is None:
                return
            try:
                data = ser.read(max(1, ser.in_waiting))
            except (serial.SerialException, OSError) as err:
                if not self._stop.is_set():
                    self._io_failure(err)
                return
            now = time.monotonic()
            if data:
                before = self._parser.counters.corrupt_total
                for frame in self._parser.feed(data):
                    self._last_rx = now
                    self._on_frame(frame, now)
                dropped = self._parser.counters.corrupt_total - before
                if dropped:
                    self._fault(
                        FaultCode.CORRUPT,
                        f"{dropped} corrupt frame(s) dropped ({dict(self._parser.counters.corrupt)} so far)",
                        limited=True,
                    )
            self._check_silence(now)

    def _check_silence(self, now: float) -> None:
        if self._hello_event.is_set() and now - self._last_rx > self.silence_timeout:
            if not self._silent:
                self._silent = True
                self.counters["silences"] += 1
                self._fault(
                    FaultCode.SILENCE,
                    f"no frame from the device for {self.silence_timeout} s; samples stopped, asking for a new HELLO",
                )
            if now - self._last_hello_req > self.silence_timeout:
                self._send_hello_req()  # recovers a device that reset and whose HELLO was lost

    def _on_frame(self, frame: P.Frame, now: float) -> None:
        self._silent = False  # the end of a silence is no fault: diagnostics()["silent"] shows it
        try:
            msg = P.decode(frame)
        except HardwareError as err:
            self.counters["protocol_errors"] += 1
            self._fault(FaultCode.PROTOCOL, f"undecodable frame: {err}", limited=True)
            return
        if not frame.type & 0x80:
            self._fault(
                FaultCode.PROTOCOL,
                f"received a host message ({P.MsgType(frame.type).name}): is "
                "the line echoing? (a tty not in raw mode, a loopback)",
                limited=True,
            )
            return
        if isinstance(msg, P.Hello):
            self._on_hello(msg, frame.seq)
            return
        if self.device is None:
            return  # no session: frames of an older session or of a device still booting
        self._track_seq(frame.seq)
        if isinstance(msg, P.SampleMsg):
            self._on_sample(msg, frame.seq, now)
        elif isinstance(msg, P.Heartbeat):
            self._check_clock(msg.t_us)
            self._device_rx_corrupt = msg.rx_corrupt
            self._on_status(msg.status)
        elif isinstance(msg, P.FaultMsg):
            self.counters["device_faults"] += 1
            word = "raised" if msg.active else "cleared"
            self._fault(FaultCode.DEVICE, f"device fault {msg.code:#06x} {word}: {msg.text}", device_code=msg.code)
        elif isinstance(msg, P.Ack):
            event = self._ping.pop(msg.seq, None)
            if event is not None:
                event.set()
        elif isinstance(msg, P.Nak):
            self._on_nak(msg)

    def _on_hello(self, hello: P.Hello, seq: int) -> None:
        problem = self._hello_problem(hello)
        if problem is not None:
            with self._cond:
                self.device = None
            self._fail(problem)
            return
        reset = self._boot_id is not None and (hello.boot_id, hello.device_id) != (self._boot_id, self._device_id)
        with self._cond:
            self.device = hello
            self._rx_seq, self._rx_t_us, self._failsafe = seq, None, None
        if reset and not self._reset_reported:
            other = "" if hello.device_id == self._device_id else f" (another device: {hello.device_id:#010x})"
            self._report_reset(f"new boot id {hello.boot_id:#010x}{other}")
        self._reset_reported = False
        self._boot_id, self._device_id = hello.boot_id, hello.device_id
        if not self._hello_event.is_set():
            self._hello_event.set()
        elif reset:
            self._send_hello_req()  # an unsolicited HELLO (boot): the device waits for a HELLO_REQ

    def _hello_problem(self, hello: P.Hello) -> HardwareError | None:
        if hello.major != P.PROTOCOL_MAJOR:
            err = VersionMismatchError(
                f"device on {self.port} speaks protocol {hello.major}.{hello.minor}, this host "
                f"{P.PROTOCOL_MAJOR}.{P.PROTOCOL_MINOR}: flash firmware for protocol {P.PROTOCOL_MAJOR}.x "
                "or install the sava_ros release matching the firmware"
            )
            self._fault(FaultCode.VERSION, str(err))
            return err
        if hello.n_valves != N_VALVES:
            return HardwareError(
                f"device on {self.port} reports {hello.n_valves} valves; sava_ros drives {N_VALVES} (seat, suspension)"
            )
        return None

    def _report_reset(self, why: str) -> None:
        self.counters["resets"] += 1
        self._fault(
            FaultCode.RESET,
            f"device reset: {why}; session restarted, the device is at its fail-safe opening until the next command",
        )
        if self.on_reset is ResetPolicy.RAISE:
            self._fail(
                DeviceResetError(
                    f"device on {self.port} reset during the run ({why}); "
                    "on_reset='raise' stops here: close and reopen to go on"
                )
            )

    def _restart_session(self, why: str) -> None:
        """A reset the HELLO did not announce (clock went backwards): drop the session, ask again."""
        self._report_reset(why)
        self._reset_reported = True
        with self._cond:
            self.device = None
        self._send_hello_req()

    def _track_seq(self, seq: int) -> None:
        if self._rx_seq is not None:
            gap = P.seq_delta(seq, self._rx_seq) - 1
            if gap:
                self.counters["seq_gaps"] += 1
                self._fault(FaultCode.SEQUENCE, f"{gap} device frame(s) lost before seq {seq}", limited=True)
        self._rx_seq = seq

    def _check_clock(self, t_us: int) -> bool:
        """False (and a session restart) when the device clock ran backwards: a reset without HELLO."""
        if self._rx_t_us is not None and t_us < self._rx_t_us:
            self._restart_session(f"its clock went back from {self._rx_t_us} us to {t_us} us")
            return False
        self._rx_t_us = t_us
        return True

    def _on_sample(self, msg: P.SampleMsg, seq: int, now: float) -> None:
        if not self._check_clock(msg.t_us):
            return
        self._on_status(msg.status)
        cmd_seq = None if msg.cmd_seq == P.SEQ_UNKNOWN else msg.cmd_seq
        if cmd_seq is not None:
            slot = self._rtt[cmd_seq % _RTT_SLOTS]
            if slot[0] == cmd_seq:
                self._cmd_rtt = now - slot[1]
        sample = Sample.from_channels(
            msg.channels(), t_device_ns=msg.t_us * 1000, t_host_ns=time.time_ns(), seq=seq, cmd_seq=cmd_seq
        )
        with self._cond:
            if len(self._samples) == self._samples.maxlen:
                self.counters["overruns"] += 1
                self._fault(FaultCode.OVERRUN, "unread samples dropped: read_sample is called too rarely", limited=True)
            self._samples.append(sample)
            self.counters["samples"] += 1
            self._cond.notify_all()

    def _on_status(self, status: int) -> None:
        failsafe = bool(status & P.Status.FAILSAFE)
        if failsafe and self._failsafe is False:
            self._fault(
                FaultCode.FAILSAFE,
                "the device went to its fail-safe opening: no command within its "
                f"{self.device.command_timeout_ms if self.device else '?'} ms watchdog",
            )
        self._failsafe = failsafe

    def _on_nak(self, nak: P.Nak) -> None:
        self.counters["naks"] += 1
        reason = P.NakReason(nak.reason).name if nak.reason in P.NakReason._value2member_map_ else nak.reason
        kind = P.MsgType(nak.type).name if nak.type in P.MsgType._value2member_map_ else f"{nak.type:#04x}"
        self._fault(
            FaultCode.NAK, f"device refused {kind} seq {nak.seq}: {reason}", device_code=nak.reason, limited=True
        )
        if nak.reason == P.NakReason.NO_SESSION and time.monotonic() - self._last_hello_req > 0.1:
            self._send_hello_req()  # it lost the session (a reset whose HELLO we missed): the HELLO tells

    # ------------------------------------------------------------------------------------ bookkeeping

    def _fault(self, code: FaultCode, message: str, *, device_code: int | None = None, limited: bool = False) -> None:
        now = time.monotonic()
        with self._cond:
            if limited and now - self._last_fault_t.get(code, -np.inf) < FAULT_REPEAT_INTERVAL:
                return
            self._last_fault_t[code] = now
            self._faults.append(Fault.now(code, message, device_code))

    def _fail(self, err: HardwareError) -> None:
        with self._cond:
            self._fatal = err
        self._hello_event.set()  # wake a waiting handshake: it raises the error

    def _io_failure(self, err: BaseException) -> None:
        msg = f"serial port {self.port} failed: {err}; close and reopen the backend once the device is back"
        self._fault(FaultCode.IO, msg)
        self._fail(HardwareError(msg))
        with self._cond:
            self._cond.notify_all()
