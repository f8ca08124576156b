"""Careless and hostile input, round two (issue 15, classes 3, 6, 7, 9 and 10): each test fails on the
behaviour before the fix and names the class it keeps fixed.

- 3: a path read from a file (metadata.yaml) never reaches outside the bag;
- 6: damage and contradictions are reported (bag info), what is readable is used (analyze), the run
  description survives repair, verify-controller counts commands, not states;
- 7: every command that writes checks its output path first: one line, exit 2, nothing written;
- 9: what comes from traffic or files is bounded where it is logged or printed;
- 10: ``sava analyze`` marks a run whose control did not happen.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from sava_ros.analysis.recorded import load_recorded_run
from sava_ros.analysis.verify import verify_controller
from sava_ros.bag import BagWriter, info, open_bag, repair
from sava_ros.bag._mcap import read_summary
from sava_ros.bag.metadata import METADATA_FILE, ROOT_KEY
from sava_ros.cli.main import main
from sava_ros.contract import RUN_INFO_KEY, JointArrays
from sava_ros.errors import StudyError
from sava_ros.files import LINE_LIMIT
from sava_ros.models.params import PlantParams
from sava_ros.safety import CommandGuard
from sava_ros.studies.spec import load_spec
from tests.bag.bagdata import samples, write_samples
from tests.replay.bags import run, write_run_bag

RUN_INFO = {RUN_INFO_KEY: json.dumps({"controller": "lyapunov", "note": "kept through repair"})}


def snapshot(root: Path) -> dict[str, tuple[int, bytes]]:
    """Every file under ``root`` with its mode and bytes (symlinks as their target)."""
    out: dict[str, tuple[int, bytes]] = {}
    for p in sorted(root.rglob("*")):
        if p.is_symlink():
            out[str(p)] = (0, os.readlink(p).encode())
        elif p.is_file():
            out[str(p)] = (p.stat().st_mode, p.read_bytes())
        else:
            out[str(p)] = (p.stat().st_mode, b"")
    return out


def flip_in_chunk(file: Path, which: float = 0.5, at: int = 300) -> None:
    """Flip one bit inside the compressed records of a chunk (the CRC or the decompression must catch it)."""
    summary = read_summary(file)
    assert summary is not None and len(summary.chunk_offsets) > 2
    offset = summary.chunk_offsets[int(which * (len(summary.chunk_offsets) - 1))] + at
    data = bytearray(file.read_bytes())
    data[offset] ^= 0x10
    file.write_bytes(bytes(data))


# ------------------------------------------------------------------ 3: paths that come from files


@pytest.fixture
def victim(tmp_path: Path) -> Path:
    """A damaged MCAP file outside the bag: the old repair rewrote it (and kept a .orig beside it)."""
    outside = tmp_path / "outside"
    outside.mkdir()
    source = write_samples(tmp_path / "src", samples(40), chunk_size=512) / "src_0.mcap"
    data = source.read_bytes()
    (outside / "victim.mcap").write_bytes(data[: len(data) // 2])
    return outside / "victim.mcap"


def bag_listing(tmp_path: Path, entry: str) -> Path:
    bag = write_samples(tmp_path / "bag", samples(40), chunk_size=512)
    meta_file = bag / METADATA_FILE
    doc = yaml.safe_load(meta_file.read_text())
    doc[ROOT_KEY]["relative_file_paths"].append(entry)
    meta_file.write_text(yaml.safe_dump(doc))
    return bag


@pytest.mark.parametrize("kind", ["dotdot", "absolute", "nested-dotdot", "symlink"])
def test_metadata_paths_outside_the_bag_are_never_read_or_rewritten(
    tmp_path: Path, victim: Path, kind: str, capsys: pytest.CaptureFixture[str]
) -> None:
    entry = {
        "dotdot": "../outside/victim.mcap",
        "absolute": str(victim),
        "nested-dotdot": "sub/../../outside/victim.mcap",
        "symlink": "link.mcap",
    }[kind]
    bag = bag_listing(tmp_path, entry)
    if kind == "symlink":
        (bag / "link.mcap").symlink_to(victim)
    before = snapshot(victim.parent)
    result = info(bag)
    assert any("outside" in p.detail or "symlink" in p.detail for p in result.problems), result.problems
    assert result.message_count == 40  # the bag's own file, read in full
    assert main(["bag", "repair", str(bag)]) == 0
    assert snapshot(victim.parent) == before  # nothing outside the bag was written, renamed or created
    listed = yaml.safe_load((bag / METADATA_FILE).read_text())[ROOT_KEY]["relative_file_paths"]
    assert listed == ["bag_0.mcap"]  # the rebuilt metadata lists the bag's own file only
    assert "Traceback" not in capsys.readouterr().err


SPEC = """base: {{road: "{road}", duration: 0.5}}
design: grid
axes: {{sava.A_vmin_ratio: [0.25, 0.3]}}
"""


@pytest.mark.parametrize("where", ["absolute", "dotdot"])
def test_a_road_csv_named_in_a_spec_file_stays_beside_it(tmp_path: Path, where: str) -> None:
    secret = tmp_path / "secret.csv"
    secret.write_text("TOPSECRET password line\n")
    specs = tmp_path / "specs"
    specs.mkdir()
    road = f"csv:{secret}" if where == "absolute" else "csv:../secret.csv"
    (specs / "bad.yaml").write_text(SPEC.format(road=road))
    with pytest.raises(StudyError) as err:
        load_spec(specs / "bad.yaml")
    assert "outside" in str(err.value) and "TOPSECRET" not in str(err.value)
    (specs / "road.csv").write_text("distance_m,height_m\n0,0\n10,0.01\n100,0\n")
    (specs / "good.yaml").write_text(SPEC.format(road="csv:road.csv"))
    spec = load_spec(specs / "good.yaml")  # relative to the spec's directory, wherever the command runs
    assert spec.base.road == f"csv:{(specs / 'road.csv').resolve()}"


# ------------------------------------------------------------------ 6: corruption that is not reported


def test_bag_info_reports_a_flipped_chunk_in_the_file_it_is_in(tmp_path: Path) -> None:
    bag = write_samples(tmp_path / "f", samples(400), chunk_size=2048)
    flip_in_chunk(bag / "f_0.mcap")
    result = info(bag)
    damaged = [p for p in result.problems if p.file == "f_0.mcap"]
    assert damaged and ("CRC" in damaged[0].detail or "decompress" in damaged[0].detail), result.problems
    assert 0 < result.message_count < 400  # what the file holds, not metadata.yaml's 400
    assert main(["bag", "info", str(bag)]) == 2


def test_bag_info_reports_counts_that_contradict_metadata(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_samples(tmp_path / "f", samples(100), chunk_size=2048)
    meta_file = bag / METADATA_FILE
    doc = yaml.safe_load(meta_file.read_text())
    doc[ROOT_KEY]["message_count"] = 9999
    doc[ROOT_KEY]["topics_with_message_count"][0]["message_count"] = 9000
    meta_file.write_text(yaml.safe_dump(doc))
    result = info(bag)
    assert result.message_count == 100 and sorted({t.message_count for t in result.topics}) == [25]
    (problem,) = result.problems
    assert problem.file == METADATA_FILE and "contradict" in problem.detail and "9999" in problem.detail
    assert main(["bag", "info", str(bag)]) == 2
    out, err = capsys.readouterr()
    assert "Messages:          100" in out and "contradict" in err


def test_analyze_uses_the_readable_chunks_of_a_damaged_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_run_bag(tmp_path / "b", run(duration=0.5), chunk_size=4096)
    flip_in_chunk(next(bag.glob("*.mcap")))
    assert main(["analyze", str(bag), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "damaged" in err and "messages metadata.yaml lists were lost" in err
    assert "control periods" in err and "longest uninterrupted stretch" in err
    rec = load_recorded_run(bag)
    assert rec.stretch is not None
    a, b = rec.stretch
    states = json.loads((tmp_path / "out" / "results.json").read_text())["runs"][0]["states"]
    assert states == b - a and 100 < states < len(rec.result.t)


def test_repair_keeps_the_run_description(tmp_path: Path) -> None:
    killed = BagWriter(tmp_path / "killed", chunk_size=1024, custom_data=RUN_INFO)
    killed.add_topic("/sava/state", "sensor_msgs/msg/JointState")
    for s in samples(60):
        if s.topic == "/sava/state":
            killed.write("/sava/state", s.data, log_time_ns=s.log_time_ns, publish_time_ns=s.log_time_ns)
    killed.flush()
    killed.abort()  # like a SIGKILLed recorder: no metadata.yaml, no summary
    closed = write_samples(tmp_path / "closed", samples(200), chunk_size=2048, custom_data=RUN_INFO)
    flip_in_chunk(closed / "closed_0.mcap")
    for bag in (tmp_path / "killed", closed):
        report = repair(bag)
        assert report.metadata_written
        meta = open_bag(bag).metadata
        assert meta is not None and meta["custom_data"] == RUN_INFO, bag


@pytest.fixture(scope="module")
def realtime_bags(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, int]:
    """A realtime bag where the controller skipped two of every three states (stale), and the same with
    one recorded command altered."""
    d = tmp_path_factory.mktemp("rt")
    sim = run(duration=0.3)
    skipped = frozenset(k for k in range(len(sim.t)) if k % 3)

    def nudge(k: int, areas: np.ndarray) -> np.ndarray:
        if k == 30:
            areas[0] = np.nextafter(areas[0], np.inf)
        return areas

    good = write_run_bag(d / "good", sim, realtime=True, skip_commands=skipped, wall_period_ns=1_000_000)
    bad = write_run_bag(d / "bad", sim, realtime=True, skip_commands=skipped, wall_period_ns=1_000_000, edit=nudge)
    return good, bad, len(sim.t) - len(skipped)


def test_verify_controller_counts_commands_on_a_realtime_bag(
    realtime_bags: tuple[Path, Path, int], capsys: pytest.CaptureFixture[str]
) -> None:
    good, bad, answered = realtime_bags
    result = verify_controller(load_recorded_run(good))
    assert result.ok and result.compared == answered and result.mismatches == 0
    assert main(["bag", "verify-controller", str(good)]) == 0
    assert f"all {answered} recorded commands reproduced" in capsys.readouterr().out
    result = verify_controller(load_recorded_run(bad))
    assert (result.ok, result.mismatches, result.compared) == (False, 1, answered)
    assert result.mismatch is not None and result.mismatch.index == 30
    assert main(["bag", "verify-controller", str(bad)]) == 1
    assert f"1 of {answered} recorded commands differ" in capsys.readouterr().out


# ------------------------------------------------------------------ 7: tracebacks for user errors


def read_only_dir(tmp_path: Path) -> Path:
    """A directory this process cannot write to: a chmod 555 one, or (root ignores modes) /sys."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        (ro / ".probe").touch()
    except OSError:
        return ro
    (ro / ".probe").unlink()
    if not os.access("/sys", os.W_OK) or not _writable("/sys"):
        return Path("/sys")
    pytest.skip("no read-only directory available")


def _writable(d: str) -> bool:
    try:
        Path(d, ".sava-probe").touch()
    except OSError:
        return False
    Path(d, ".sava-probe").unlink()
    return True


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run_bag(tmp_path_factory.mktemp("small") / "b", run(duration=0.1))


#: Every command that writes: (argv before the output, its flag, file or directory output, argv after).
WRITERS: dict[str, tuple[Callable[[Path], list[str]], str, str]] = {
    "simulate": (lambda bag: ["simulate", "--duration", "0.05"], "--out", "file.csv"),
    "tune": (lambda bag: ["tune", "--model", "lumped", "--maxiter", "1", "--popsize", "2"], "--out", "file.yaml"),
    "sweep": (lambda bag: ["sweep", "config/sweeps/sweep_example.yaml", "--no-progress"], "--out", "dir"),
    "reproduce": (lambda bag: ["reproduce", "--quick", "--no-progress"], "--out", "dir"),
    "analyze": (lambda bag: ["analyze", str(bag)], "--out", "dir"),
    "bag export": (lambda bag: ["bag", "export", str(bag)], "--csv", "dir"),
    "graph": (lambda bag: ["graph", "--duration", "0.1"], "--bag", "dir"),
}
BAD_PATHS = ("directory", "file", "devnull", "devnull-child", "read-only", "under-a-file")


def bad_path(kind: str, output: str, sandbox: Path) -> Path | None:
    """The bad output path of ``kind`` for a file or directory output (None: not bad for this output)."""
    suffix = Path(output).suffix
    name = "x" + suffix
    if kind == "directory":  # a directory where a file goes
        return sandbox / "adir" / ("y" + suffix) if suffix else None
    if kind == "file":  # a file where a directory goes
        return None if suffix else sandbox / "afile"
    if kind == "devnull":
        return Path("/dev/null")
    if kind == "devnull-child":
        return Path("/dev/null") / name
    if kind == "read-only":
        return read_only_dir(sandbox) / name if sandbox.exists() else sandbox / name
    return sandbox / "afile" / "sub" / name  # under-a-file: its parent cannot be created


@pytest.mark.parametrize(
    ("command", "kind"),
    [(c, k) for c, (_, _, output) in WRITERS.items() for k in BAD_PATHS if bad_path(k, output, Path("/x")) is not None],
)
def test_every_writing_command_refuses_a_bad_output_path_in_one_line(
    command: str, kind: str, tmp_path: Path, small_bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before_argv, flag, output = WRITERS[command]
    sandbox = tmp_path / "sandbox"
    sandbox.mkdir()
    (sandbox / "afile").write_text("keep\n")
    (sandbox / "adir").mkdir()
    (sandbox / "adir" / ("y" + Path(output).suffix)).mkdir() if Path(output).suffix else None
    path = bad_path(kind, output, sandbox)
    assert path is not None
    before = snapshot(sandbox)
    capsys.readouterr()
    assert main([*before_argv(small_bag), flag, str(path)]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"sava {command.split()[0]}: error: "), err
    assert path.name in lines[0] or str(path.parent) in lines[0]
    assert snapshot(sandbox) == before
    assert not Path("/sys/x").exists() and not Path("/sys/x.csv").exists()


#: Every option that reads a file the user names: (argv with FILE where the bad input goes).
READERS = {
    "simulate --params": ["simulate", "--duration", "0.01", "--params", "FILE", "--out", "OUT.csv"],
    "simulate --road csv:": ["simulate", "--duration", "0.01", "--road", "csv:FILE", "--out", "OUT.csv"],
    "sweep SPEC": ["sweep", "FILE", "--out", "OUT"],
    "analyze BAG": ["analyze", "FILE", "--out", "OUT"],
    "analyze --params": ["analyze", "BAG", "--params", "FILE", "--out", "OUT"],
    "bag info": ["bag", "info", "FILE"],
    "bag export": ["bag", "export", "FILE", "--csv", "OUT"],
    "bag repair": ["bag", "repair", "FILE"],
    "verify-controller BAG": ["bag", "verify-controller", "FILE"],
    "verify-controller --gains": ["bag", "verify-controller", "BAG", "--gains", "FILE"],
    "verify-controller --params": ["bag", "verify-controller", "BAG", "--params", "FILE"],
}
BAD_INPUTS = ("directory", "devnull", "binary", "missing", "under-a-file")


@pytest.mark.parametrize("kind", BAD_INPUTS)
@pytest.mark.parametrize("option", list(READERS))
def test_every_input_option_answers_a_bad_file_without_a_traceback(
    option: str, kind: str, tmp_path: Path, small_bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "afile").write_text("keep\n")
    (tmp_path / "binary").write_bytes(bytes(range(256)) * 4)
    bad = {
        "directory": tmp_path,
        "devnull": Path("/dev/null"),
        "binary": tmp_path / "binary",
        "missing": tmp_path / "missing.yaml",
        "under-a-file": tmp_path / "afile" / "x",
    }[kind]
    out = tmp_path / "out"
    argv = [
        str(bad) if a == "FILE" else f"csv:{bad}" if a == "csv:FILE" else str(small_bag) if a == "BAG" else a
        for a in READERS[option]
    ]
    argv = [str(out) + a[3:] if a.startswith("OUT") else a for a in argv]
    capsys.readouterr()
    code = main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.split("\n") if line.strip() and "warning:" not in line]
    assert "Traceback" not in err and code in (0, 2), err
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("sava "), err


@pytest.mark.ros
@pytest.mark.parametrize(
    ("node", "ros_args"),
    [
        ("sava-recorder", ["-p", "use_sim_time:=5", "-p", "path:=bags/never"]),
        ("sava-plant", ["-p", "use_sim_time:=[1, 2]"]),
        ("sava-recorder", ["-p", "path:=/dev/null"]),
        ("sava-road", ["-p", "summary_path:=/dev/null/road.json"]),  # refused before the run, not after
    ],
)
def test_node_refuses_malformed_ros_args_in_one_line(ros_domain: object, node: str, ros_args: list[str]) -> None:
    exe = Path(sys.executable).parent / node
    proc = subprocess.run([str(exe), "--ros-args", *ros_args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "[ERROR]" in line]
    assert len(errors) == 1, proc.stderr
    assert "[INFO]" not in proc.stderr  # no node started its run


@pytest.mark.ros
def test_valve_driver_takes_a_float_list_written_in_whole_numbers(ros_domain: object) -> None:
    import rclpy
    from rclpy.node import Node

    from sava_ros.hardware.options import SimOptions
    from sava_ros.nodes.params import declare_dataclass_parameters, read_dataclass_parameters

    ones = "[" + ", ".join(["0"] * 10 + ["1"]) + "]"
    context = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "-p", f"sim.noise_std:={ones}"], context=context)
    try:
        node = Node("driver_params", context=context)
        declare_dataclass_parameters(node, SimOptions, prefix="sim.")
        options = read_dataclass_parameters(node, SimOptions, prefix="sim.")
        assert options.noise_std == (0.0,) * 10 + (1.0,)
        assert options.backend_options()["noise"] == {"area_suspension": 1.0}
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


# ------------------------------------------------------------------ 9: hostile traffic that costs the loop

HUGE_NAME = "x" * 1_000_000


def test_a_rejected_command_with_a_huge_name_has_a_bounded_reason() -> None:
    guard = CommandGuard(PlantParams(), command_timeout=0.05)
    msg = JointArrays((HUGE_NAME,), np.array([1e-5]), np.zeros(0), np.zeros(0), 0)
    assert not guard.submit_command(msg, 0.0)
    reason = guard.status(0.0).last_reason
    assert "valve command lacks" in reason and len(reason) < LINE_LIMIT


@pytest.fixture
def default_context(ros_domain: object) -> Iterator[None]:
    import rclpy

    rclpy.init()
    try:
        yield
    finally:
        rclpy.try_shutdown()


@pytest.mark.ros
def test_the_plant_logs_a_hostile_command_in_a_bounded_line(
    default_context: None, capfd: pytest.CaptureFixture[str]
) -> None:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from sava_ros.nodes.plant import PlantNode

    node = PlantNode([])
    try:
        hostile = JointState(name=["valve_seat\n[FAKE] injected", HUGE_NAME], position=[1e-5, 1e-5])
        node._offer_command(serialize_message(hostile), 0.0)
        node.get_logger().warn(f"a topic named {HUGE_NAME}")  # every line of a node, whatever it quotes
    finally:
        node.destroy_node()
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if "valve command" in line or "a topic named" in line]
    assert len(lines) == 2, err[:2000]
    assert all(len(line) < LINE_LIMIT + 200 for line in err.splitlines())
    assert "valve_seat\\n[FAKE] injected" in err and not any(line.startswith("[FAKE]") for line in err.splitlines())


def test_cli_lines_quoting_a_bag_s_names_are_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_samples(tmp_path / "h", samples(20), chunk_size=1024)
    meta_file = bag / METADATA_FILE
    doc = yaml.safe_load(meta_file.read_text())
    doc[ROOT_KEY]["storage_identifier"] = HUGE_NAME
    meta_file.write_text(yaml.safe_dump(doc))
    assert main(["bag", "info", str(bag)]) == 2
    out, err = capsys.readouterr()
    assert all(len(line) <= LINE_LIMIT + 50 for line in (out + err).splitlines())
    assert "storage 'xxxx" in out + err


# ------------------------------------------------------------------ 10: runs that failed but exit 0


def test_analyze_marks_a_degraded_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = run(duration=0.3)
    unanswered = frozenset(range(50, len(sim.t)))  # the controller stopped after 50 of 300 periods
    degraded = write_run_bag(tmp_path / "deg", sim, skip_commands=unanswered)
    stale = write_run_bag(tmp_path / "stale", sim, realtime=True, plant_values={"road_stale_steps": "37"})
    healthy = write_run_bag(tmp_path / "ok", sim)
    for bag, why in ((degraded, "only 50 of 300 steps"), (stale, "37 steps ran on a stale road sample")):
        out = tmp_path / f"out_{bag.name}"
        assert main(["analyze", str(bag), "--out", str(out)]) == 0
        err = capsys.readouterr().err
        assert f"WARNING: {bag}: degraded run: {why}" in err, err
        report = (out / "report.md").read_text()
        assert f"**WARNING: {bag}: degraded run: {why}" in report and "| DEGRADED |" in report
        assert why in json.loads((out / "results.json").read_text())["runs"][0]["degraded"]
    assert main(["analyze", str(healthy), "--out", str(tmp_path / "out_ok")]) == 0
    assert "degraded" not in capsys.readouterr().err
    assert json.loads((tmp_path / "out_ok" / "results.json").read_text())["runs"][0]["degraded"] == ""


def test_analyze_judges_a_graph_bag_by_the_plant_s_diagnostics(tmp_path: Path) -> None:
    sim = run(duration=0.2)
    bag = write_run_bag(tmp_path / "b", sim, plant_values={"commands_accepted": "20", "steps": "200"})
    assert load_recorded_run(bag).degraded.startswith("only 20 of 200 steps had an accepted valve command")


@pytest.fixture(autouse=True)
def _restore_modes(tmp_path: Path) -> Iterator[None]:
    """chmod 555 directories would stop pytest from removing tmp_path."""
    yield
    for p in tmp_path.rglob("*"):
        if p.is_dir() and not p.is_symlink():
            p.chmod(0o755)
    shutil.rmtree(tmp_path, ignore_errors=True)
