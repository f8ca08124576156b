"""A tiny sweep shared by the study tests, its reference rows (computed without Dask), and engines."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest

from sava_ros.studies.engine import Engine, open_engine
from sava_ros.studies.spec import SweepSpec, parse_spec
from sava_ros.studies.sweep import rows_frame, run_batch

#: 2 x 3 grid of 0.5 s white-noise runs: a few seconds of work, every metric defined.
TINY: dict = {
    "name": "tiny",
    "base": {"road": "white-noise", "duration": 0.5, "seed": 3},
    "axes": {"sava.A_vmin_ratio": [0.25, 0.4], "fluid.beta": ["0.5e9", "1.0e9", "2.0e9"]},
}
#: Seconds to wait for external Dask processes to come up.
START_TIMEOUT_S = 60.0


@pytest.fixture(scope="session")
def tiny_spec() -> SweepSpec:
    return parse_spec(TINY)


@pytest.fixture(scope="session")
def reference(tiny_spec: SweepSpec) -> pd.DataFrame:
    """The rows of TINY in this process, one point at a time: what every engine must reproduce exactly."""
    return rows_frame([row for pt in tiny_spec.points() for row in run_batch([pt])])


@pytest.fixture(scope="module")
def engine2() -> Iterator[Engine]:
    with open_engine(workers=2) as engine:
        yield engine


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _dask(*args: str) -> subprocess.Popen:
    exe = Path(sys.executable).with_name("dask")
    return subprocess.Popen(
        [str(exe), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )


@pytest.fixture
def external_cluster() -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """`dask scheduler` and two `dask worker` processes on localhost (random port); killed afterwards."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")]
    try:
        procs += [
            _dask("worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--death-timeout", "60")
            for _ in range(2)
        ]
        from distributed import Client

        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            try:
                with Client(address, timeout=5) as client:
                    client.wait_for_workers(2, timeout=START_TIMEOUT_S)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        yield address, procs
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)
