"""Disk faults while recording: a file-size limit (RLIMIT_FSIZE -> EFBIG) and a full small filesystem
(a 1 MiB tmpfs -> ENOSPC). The recorder must end with one error line naming the bag and the cause and a
non-zero exit, without hanging; the bag must be readable up to that point, and repairable."""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from sava_ros.graph.launcher import Launcher, NodeSpec
from tests.reliability.graphs import controller_spec, plant_spec, recorder_spec, road_spec, sava, topic_counts

pytestmark = pytest.mark.ros

#: File-size limit of the recorder process [bytes]: a few chunks of a 1 kHz graph.
FSIZE_LIMIT = 256 * 1024
#: Size of the small filesystem [MiB].
TMPFS_MIB = 1
#: The recorder must have given up within this long after the graph started [s] (start-up included).
RECORDER_GIVES_UP_S = 90.0
#: Exit code of a node stopped by a SavaError (sava_ros.nodes.runtime.EXIT_SAVA_ERROR).
EXIT_SAVA_ERROR = 2
RUN_S = 120.0


def start_recorder(bag: Path, log_dir: Path) -> subprocess.Popen[str]:
    """The recorder as its own process, ignoring SIGXFSZ (an ignored signal stays ignored across exec), so
    a write past a file-size limit set later fails with EFBIG instead of killing it."""

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    env = {**os.environ, "ROS_LOG_DIR": str(log_dir), "PYTHONUNBUFFERED": "1"}  # logs: not under the limit's bag
    return subprocess.Popen(
        recorder_spec(bag).argv,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=limit,
        start_new_session=True,
    )


def record_until_the_disk_fails(
    bag: Path, tmp_path: Path, launch: Callable[..., Launcher], fsize: int | None
) -> tuple[int, str, float]:
    """Run the realtime graph into a recorder that hits the disk fault; (exit code, output, seconds).

    A file-size limit ``fsize`` is set (``prlimit``) only once the bag holds states: set at the start, it
    would also bound DDS's shared-memory segments, and on a slow start the road's look-ahead alone could
    fill it before the first state (both seen: a bag of road samples only)."""
    rec = start_recorder(bag, tmp_path / "logs")
    try:
        specs: list[NodeSpec] = [
            road_spec(RUN_S),
            controller_spec(subscribers=1),
            plant_spec(RUN_S, subscribers=2, finishes=False),
        ]
        graph = launch(specs)
        t0 = time.monotonic()
        if fsize is not None:
            limit_when_recording(rec, bag, fsize)
        try:
            out, _ = rec.communicate(timeout=RECORDER_GIVES_UP_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the recorder did not stop within {RECORDER_GIVES_UP_S:g} s of a disk fault (hang)")
        elapsed = time.monotonic() - t0
        graph.check()  # the rest of the graph did not die with the recorder
        return rec.returncode, out, elapsed
    finally:
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
            rec.wait(timeout=10.0)


def limit_when_recording(rec: subprocess.Popen[str], bag: Path, fsize: int) -> None:
    """Set the recorder's RLIMIT_FSIZE to the bag file's size plus ``fsize`` once it holds states."""
    deadline = time.monotonic() + RECORDER_GIVES_UP_S
    while time.monotonic() < deadline and rec.poll() is None:
        files = sorted(bag.glob("*.mcap"))
        if files and topic_counts(bag, strict=False).get("/sava/state", 0) > 0:
            size = files[0].stat().st_size + fsize
            resource.prlimit(rec.pid, resource.RLIMIT_FSIZE, (size, size))
            return
        time.sleep(0.5)
    pytest.fail("the recorder wrote no state within the time allowed (the graph did not start)")


def check_failed_recording(bag: Path, code: int, out: str, cause: str) -> None:
    print(f"\nrecorder output on {cause}:\n    " + "\n    ".join(out.strip().splitlines()[-6:]))
    assert code == EXIT_SAVA_ERROR, out
    assert "Traceback" not in out, out
    errors = [ln for ln in out.splitlines() if "[ERROR]" in ln]
    assert len(errors) == 1, errors
    assert str(bag) in errors[0] and cause in errors[0], errors[0]
    readable = topic_counts(bag, strict=False)
    assert readable.get("/sava/state", 0) > 0, readable
    info = sava("bag", "info", str(bag))
    assert info.returncode in (0, 2) and "Traceback" not in info.stderr, info.stderr
    print(f"  bag readable up to the fault: {sum(readable.values())} messages {readable}")


def repair_elsewhere(bag: Path, dest: Path) -> None:
    """Repair a copy (the full disk has no room for the rewrite) and read it strictly."""
    copy = dest / bag.name
    shutil.copytree(bag, copy)
    readable = topic_counts(copy, strict=False)
    fixed = sava("bag", "repair", str(copy))
    assert fixed.returncode == 0, fixed.stdout + fixed.stderr
    assert topic_counts(copy) == readable
    assert sava("bag", "info", str(copy)).returncode == 0


def test_file_size_limit_ends_the_recorder_with_one_clear_line(tmp_path: Path, launch: Callable[..., Launcher]) -> None:
    bag = tmp_path / "bag"
    code, out, elapsed = record_until_the_disk_fails(bag, tmp_path, launch, FSIZE_LIMIT)
    check_failed_recording(bag, code, out, "File too large")
    print(f"  recorder ended {elapsed:.1f} s after the graph started")
    repair_elsewhere(bag, tmp_path / "copy")


@pytest.fixture
def small_fs(tmp_path: Path) -> Iterator[Path]:
    """A TMPFS_MIB tmpfs mounted for the test (root only), unmounted however the test ends."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    proc = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={TMPFS_MIB}m", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root and mount rights): {proc.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


@pytest.mark.slow
def test_full_filesystem_ends_the_recorder_with_one_clear_line(
    tmp_path: Path, small_fs: Path, launch: Callable[..., Launcher]
) -> None:
    bag = small_fs / "bag"
    code, out, elapsed = record_until_the_disk_fails(bag, tmp_path, launch, None)
    check_failed_recording(bag, code, out, "No space left on device")
    print(f"  recorder ended {elapsed:.1f} s after the graph started")
    (tmp_path / "copy").mkdir()
    repair_elsewhere(bag, tmp_path / "copy")
