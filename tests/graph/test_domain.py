"""Domain leases: distinct ids while held, exclusive across processes, freed on release or death."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from sava_ros.errors import GraphError
from sava_ros.graph.domain import DOMAIN_IDS, allocate_domain, isolated_env

HOLDER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from sava_ros.graph.domain import allocate_domain
    lease = allocate_domain(ids=[int(sys.argv[1])], lock_dir=Path(sys.argv[2]))
    print("held", lease.domain_id, flush=True)
    time.sleep(600)
    """
)


def test_leases_are_distinct_while_held(tmp_path) -> None:
    ids = range(30, 33)
    leases = [allocate_domain(ids=ids, lock_dir=tmp_path) for _ in ids]
    try:
        assert sorted(lease.domain_id for lease in leases) == list(ids)
        with pytest.raises(GraphError, match="held by other runs"):
            allocate_domain(ids=ids, lock_dir=tmp_path)
    finally:
        for lease in leases:
            lease.release()
    with allocate_domain(ids=ids, lock_dir=tmp_path) as again:
        assert again.domain_id in ids


def test_a_lease_held_by_another_process_is_skipped_and_freed_when_it_dies(tmp_path) -> None:
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, "41", str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().split() == ["held", "41"]
        with allocate_domain(ids=[41, 42], lock_dir=tmp_path) as lease:
            assert lease.domain_id == 42
    finally:
        holder.kill()
        holder.wait()
    with allocate_domain(ids=[41], lock_dir=tmp_path) as lease:  # the kernel dropped the dead holder's lock
        assert lease.domain_id == 41


def test_env_isolates_and_names_the_rmw(tmp_path) -> None:
    base = {"PATH": "/bin", "ROS_DOMAIN_ID": "0", "ROS_LOCALHOST_ONLY": "0", "ROS_STATIC_PEERS": "10.0.0.9"}
    env = isolated_env(57, base)
    assert env == {
        "PATH": "/bin",
        "ROS_DOMAIN_ID": "57",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    }
    lease = allocate_domain(lock_dir=tmp_path)
    assert lease.domain_id in DOMAIN_IDS and lease.env(base)["ROS_DOMAIN_ID"] == str(lease.domain_id)
    lease.release()
    with pytest.raises(GraphError, match="released"):
        lease.env()


def test_empty_range_is_an_error(tmp_path) -> None:
    with pytest.raises(GraphError, match="no ROS domain ids"):
        allocate_domain(ids=[], lock_dir=tmp_path)
