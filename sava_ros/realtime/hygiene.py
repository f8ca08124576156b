"""Real-time hygiene for one node process, each step optional (ros2-realtime-examples' recipes).

Applied once, after set-up and before the loop starts, so that set-up may allocate and the loop does not
fault in memory or wait for the garbage collector:

- ``cpus``: CPU affinity of the process (every thread; DDS threads included);
- ``priority``: SCHED_FIFO priority (1-99) for every thread of the process: the loop thread and the DDS
  threads that deliver its messages (with the middleware left at SCHED_OTHER, a busy machine delays the
  receive thread that wakes the loop, and the loop's own priority buys nothing; the threads block on
  sockets and shared memory, so they cannot starve the CPU);
- ``lock_memory``: ``mlockall(MCL_CURRENT | MCL_FUTURE)``: no page faults in the loop;
- ``freeze_gc``: ``gc.freeze()`` moves every object of the set-up into a permanent generation and the
  automatic collector is turned off for the run; the loop calls :func:`collect_garbage` at a moment of
  its choosing (right after a tick), so a collection never lands inside a period.
- ``cpu_dma_latency_us``: a PM QoS request on ``/dev/cpu_dma_latency`` (what cyclictest does), held
  while the process runs: the CPUs stay out of idle states deeper than this wake-up latency (0: they only
  poll). On an idle machine most of a cross-process round trip is the CPUs waking up (the bare round trip
  of ``benchmarks/bench_graph.py``, p50 195 us without, 52 us with 0, load 0.1); it costs power (and,
  on a VM, host CPU), so it is for a dedicated bench machine;
- the timer slack of the loop thread is set to 1 ns when any step is on, so an absolute-deadline sleep
  wakes on time (Linux adds 50 us by default to a SCHED_OTHER thread's timers).

What the system refuses (no permission for SCHED_FIFO, an RLIMIT_MEMLOCK too small, a CPU that is not
there) is reported in one line each and the node goes on without it: a node must still run on a laptop.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import struct
import time
from dataclasses import dataclass, field

_MCL_CURRENT, _MCL_FUTURE = 1, 2
_PR_SET_TIMERSLACK = 29


@dataclass
class HygieneReport:
    """What :func:`apply_hygiene` could and could not do, one short line each."""

    applied: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)

    def diagnostics(self) -> dict[str, object]:
        return {"rt_applied": "; ".join(self.applied) or "none", "rt_refused": "; ".join(self.refused) or "none"}


def _libc() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    except OSError:
        return None


#: Open PM QoS requests: the kernel keeps a request only while its file descriptor is open.
_PM_QOS_FDS: list[int] = []


def apply_hygiene(
    *,
    cpus: tuple[int, ...] = (),
    priority: int = 0,
    lock_memory: bool = False,
    freeze_gc: bool = False,
    cpu_dma_latency_us: int = -1,
) -> HygieneReport:
    """Apply the steps asked for (see the module doc); never raises for what the system refuses."""
    report = HygieneReport()
    libc = _libc()
    if cpus:
        available = os.sched_getaffinity(0)
        wanted = set(cpus)
        if not wanted <= available:
            report.refused.append(
                f"cpu affinity {sorted(wanted)}: CPUs {sorted(wanted - available)} are not "
                f"available (this process may use {sorted(available)})"
            )
        else:
            try:
                for tid in _threads():
                    os.sched_setaffinity(tid, wanted)
                report.applied.append(f"cpu affinity {sorted(wanted)}")
            except OSError as err:
                report.refused.append(f"cpu affinity {sorted(wanted)}: {err.strerror}")
    if priority:
        try:
            for tid in _threads():
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            report.applied.append(f"SCHED_FIFO priority {priority} (loop and DDS threads)")
        except (OSError, ValueError) as err:
            why = err.strerror if isinstance(err, OSError) else str(err)
            report.refused.append(
                f"SCHED_FIFO priority {priority}: {why} (needs CAP_SYS_NICE or an rtprio limit, e.g. ulimit -r 99)"
            )
    if lock_memory:
        if libc is None or libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            errno = ctypes.get_errno() if libc is not None else 0
            report.refused.append(
                f"mlockall: {os.strerror(errno) if errno else 'no libc'} (needs CAP_IPC_LOCK or a large enough "
                "ulimit -l)"
            )
        else:
            report.applied.append("mlockall")
    if freeze_gc:
        gc.collect()
        gc.freeze()
        gc.disable()
        report.applied.append(f"gc frozen ({gc.get_freeze_count()} objects), collected off the loop")
    if cpu_dma_latency_us >= 0:
        try:
            fd = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
            os.write(fd, struct.pack("i", cpu_dma_latency_us))
            _PM_QOS_FDS.append(fd)
            report.applied.append(f"cpu_dma_latency {cpu_dma_latency_us} us")
        except OSError as err:
            report.refused.append(
                f"cpu_dma_latency {cpu_dma_latency_us} us: {err.strerror} (needs root and /dev/cpu_dma_latency)"
            )
    on = cpus or priority or lock_memory or freeze_gc or cpu_dma_latency_us >= 0
    if on and libc is not None and libc.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0:
        report.applied.append("timer slack 1 ns")
    return report


def collect_garbage() -> float:
    """One young-generation collection (with the collector off, at the loop's chosen moment); seconds it took."""
    t0 = time.perf_counter()
    gc.collect(1)
    return time.perf_counter() - t0


def _threads() -> list[int]:
    """Thread ids of this process (affinity is per thread on Linux)."""
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]
