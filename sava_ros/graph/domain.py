"""One private ROS domain per run, so two runs (or two tests) on one machine never hear each other.

A domain id is taken from :data:`DOMAIN_IDS` by holding an exclusive ``fcntl.flock`` on a lock file under
the temporary directory for the run's lifetime. The kernel drops the lock when the holder dies, so a
crashed run never leaves a domain reserved and no clean-up of stale files is needed. The environment for
child processes also keeps discovery on this host and names the RMW, so the graph does not depend on
what the calling shell exported.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType

from sava_ros.errors import GraphError

#: Ids handed out. FastDDS on Linux accepts 0-101 (UDP port = 7400 + 250 * id + offsets); 0 is everyone's
#: default and the low ids are what people pick by hand, so runs stay in 20-99.
DOMAIN_IDS: range = range(20, 100)
RMW_IMPLEMENTATION = "rmw_fastrtps_cpp"
#: Variables that would widen discovery beyond this host or route it elsewhere; removed from the child env.
#: ROS_LOCALHOST_ONLY is Jazzy's deprecated spelling: rcl prints a warning when it is set and lets it
#: override ROS_AUTOMATIC_DISCOVERY_RANGE, so it is dropped rather than set (docs/ros_runtime.md).
_WIDENING_VARS = ("ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY", "ROS_DISCOVERY_SERVER")


def default_lock_dir() -> Path:
    return Path(tempfile.gettempdir()) / "sava_ros_domains"


def isolated_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """``base`` (default ``os.environ``) set up for domain ``domain_id``, localhost-only, FastDDS."""
    env = dict(os.environ if base is None else base)
    for var in _WIDENING_VARS:
        env.pop(var, None)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["RMW_IMPLEMENTATION"] = RMW_IMPLEMENTATION
    return env


@dataclass
class DomainLease:
    """A domain id held for as long as this object is open (a context manager)."""

    domain_id: int
    lock_path: Path
    _fd: int | None = field(default=None, repr=False)

    def env(self, base: Mapping[str, str] | None = None) -> dict[str, str]:
        """The environment for child processes (and for this one) of this run."""
        if self._fd is None:
            raise GraphError(f"ROS domain {self.domain_id} was already released; allocate a new one")
        return isolated_env(self.domain_id, base)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing drops the flock
            self._fd = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.release()


def allocate_domain(*, ids: Iterable[int] = DOMAIN_IDS, lock_dir: Path | None = None) -> DomainLease:
    """Lock the first free domain id, trying ``ids`` from a random start so parallel runs rarely collide.

    Raises ``GraphError`` when every id is held.
    """
    candidates = list(ids)
    if not candidates:
        raise GraphError("no ROS domain ids to choose from; pass a non-empty range")
    lock_dir = default_lock_dir() if lock_dir is None else lock_dir
    lock_dir.mkdir(parents=True, exist_ok=True)
    start = random.randrange(len(candidates))
    for domain_id in candidates[start:] + candidates[:start]:
        path = lock_dir / f"domain_{domain_id}.lock"
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except PermissionError:  # another user's lock file: treat the id as taken
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())  # who holds it, for a human looking at /tmp
        return DomainLease(domain_id, path, fd)
    raise GraphError(
        f"all ROS domain ids {candidates[0]}-{candidates[-1]} are held by other runs (locks in {lock_dir}); "
        "wait for one to finish or stop it"
    )
