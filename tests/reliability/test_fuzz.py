"""Hostile input, fuzzed: whatever arrives, each entry point answers with a result or its own clear error.

- the command safety layer: any JointArrays (names, ragged arrays, NaN/inf/huge) -> valve areas always
  finite and inside [A_vmin, A_vmax];
- the bag reader on truncated, bit-flipped and random files -> a BagError, never another exception,
  never a hang (a per-example alarm), bounded memory (tracemalloc peak);
- the CSV road loader on arbitrary text -> a profile or a RoadError with a line number;
- the YAML parameter loader on arbitrary documents and text -> PlantParams or ConfigFileError /
  ParameterError.

Example counts are bounded so the module fits CI; each test prints how many inputs it tried (``-s``).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import signal
import tempfile
import tracemalloc
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sava_ros.bag import info, open_bag
from sava_ros.bag._mcap import read_summary
from sava_ros.contract import VALVE_ENTRIES, JointArrays
from sava_ros.errors import BagError, ConfigFileError, ParameterError, RoadError
from sava_ros.files import quote
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams, load_params, save_params, to_dict
from sava_ros.road.measured import CsvRoad, read_profile_csv
from sava_ros.safety import CommandGuard

#: Examples per fuzzer: enough to hit every branch of these small parsers, small enough for CI.
GUARD_EXAMPLES = 400
BAG_EXAMPLES = 200
CSV_EXAMPLES = 600
YAML_EXAMPLES = 600
#: A damaged bag of ~100 kB must be read within this much wall time [s]; a hang trips the alarm.
BAG_TIMEOUT_S = 10.0
#: Peak Python memory while reading one damaged ~100 kB bag [bytes]: the scanner checks every length
#: against the bytes left, so memory follows the file size; 64 MiB is generous and far below what an
#: unchecked length field (up to 2**64) would ask for.
BAG_PEAK_BYTES = 64 * 2**20

SETTINGS = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large],
}
tried: dict[str, int] = {}


def count(name: str) -> None:
    tried[name] = tried.get(name, 0) + 1


def run(name: str, prop: Any, *args: Any) -> None:
    """Run the property ``prop``, then print how many inputs it was given (shrinking included)."""
    tried[name] = 0
    prop(*args)
    print(f"\n{name}: fuzzed {tried[name]} inputs")
    assert tried[name] > 0


# ------------------------------------------------------------------------------------ command guard

PARAMS = PlantParams()
LIMITS = hyd.area_limits(PARAMS)
hostile_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, float("nan"), float("inf"), -float("inf"), 1e-6, -1.0, 1.0]),
)
names = st.lists(st.one_of(st.sampled_from([*VALVE_ENTRIES, "valve_extra", ""]), st.text(max_size=12)), max_size=5)


@st.composite
def joint_arrays(draw: st.DrawFn) -> JointArrays:
    n = draw(names)
    length = draw(st.one_of(st.just(len(n)), st.integers(0, 6)))  # often consistent, sometimes ragged
    arr = lambda k: np.array(draw(st.lists(hostile_float, min_size=k, max_size=k)), dtype=float)  # noqa: E731
    return JointArrays(
        tuple(n),
        arr(length),
        arr(draw(st.integers(0, 4))),
        arr(draw(st.integers(0, 4))),
        draw(st.integers(0, 2**63 - 1)),
    )


@settings(max_examples=GUARD_EXAMPLES, **SETTINGS)
@given(st.lists(st.tuples(joint_arrays(), st.floats(0.0, 1.0)), min_size=1, max_size=8))
def guard_property(batch: list[tuple[JointArrays, float]]) -> None:
    count("guard")
    guard = CommandGuard(PARAMS, command_timeout=0.01)
    t = 0.0
    for msg, dt in batch:
        t += dt
        accepted = guard.submit_command(msg, t)
        for when in (t, t + 0.005, t + 1.0):
            out = guard.output(when)
            assert out.shape == (2,) and np.all(np.isfinite(out))
            assert np.all(out >= LIMITS[:, 0]) and np.all(out <= LIMITS[:, 1])
        if accepted:  # an accepted command names both valves with finite values, and is applied clamped
            index = {name: k for k, name in enumerate(msg.names)}
            want = np.clip([msg.position[index[v]] for v in VALVE_ENTRIES], LIMITS[:, 0], LIMITS[:, 1])
            np.testing.assert_array_equal(guard.output(t), want)


def test_guard_output_is_always_finite_and_inside_the_valve_limits() -> None:
    run("guard", guard_property)


# ---------------------------------------------------------------------------------------- bag reader


class _Hang(BaseException):
    """Raised by the alarm; a BaseException so that no ``except OSError`` in the reader can swallow it."""


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    def fire(signum: int, frame: object) -> None:
        raise _Hang(f"reading took longer than {seconds:g} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@pytest.fixture(scope="module")
def bag_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """One real small-chunk zstd bag file of 400 messages on four topics (~100 kB)."""
    from tests.bag.bagdata import samples, write_samples

    bag = write_samples(tmp_path_factory.mktemp("fuzzbag") / "f", samples(400), chunk_size=2048)
    return (bag / "f_0.mcap").read_bytes()


damage = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0)),
    st.tuples(st.just("flip"), st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 7)), min_size=1, max_size=20)),
    st.tuples(st.just("overwrite"), st.tuples(st.floats(0.0, 1.0), st.binary(min_size=1, max_size=64))),
    st.tuples(st.just("random"), st.binary(max_size=4096)),
    st.tuples(st.just("magic+random"), st.binary(max_size=4096)),
)


def damaged(data: bytes, how: tuple[str, Any]) -> bytes:
    kind, arg = how
    if kind == "truncate":
        return data[: int(arg * len(data))]
    if kind == "flip":
        out = bytearray(data)
        for where, bit in arg:
            out[min(int(where * len(out)), len(out) - 1)] ^= 1 << bit
        return bytes(out)
    if kind == "overwrite":
        where, blob = arg
        k = int(where * len(data))
        return data[:k] + blob + data[k + len(blob) :]
    if kind == "random":
        return arg
    return b"\x89MCAP0\r\n" + arg


def read_everything(path: Path) -> int:
    """Read and decode every message, then describe the bag; return the messages read."""
    n = 0
    bag = open_bag(path)
    for m in bag.messages():
        bag.decode(m)
        n += 1
    info(path)
    return n


@settings(max_examples=BAG_EXAMPLES, **SETTINGS)
@given(how=damage)
def bag_property(tmp_path: Path, bag_bytes: bytes, how: tuple[str, Any]) -> None:
    count("bag")
    path = tmp_path / "x.mcap"
    path.write_bytes(damaged(bag_bytes, how))
    tracemalloc.start()
    try:
        with time_limit(BAG_TIMEOUT_S):
            try:
                read_everything(path)
            except BagError as err:
                assert str(err)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < BAG_PEAK_BYTES, f"reading a damaged {path.stat().st_size} B file peaked at {peak} B"


def test_damaged_bag_files_give_a_bag_error_and_nothing_else(tmp_path: Path, bag_bytes: bytes) -> None:
    run("bag", bag_property, tmp_path, bag_bytes)


# ------------------------------------------------------------------------------------ CSV road loader

csv_cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**6), 10**6).map(str),
    st.sampled_from(
        [
            "",
            " ",
            "nan",
            "inf",
            "-inf",
            "1e400",
            "1_000",
            "0x10",
            "distance_m",
            "height_m",
            "１",
            "1e-320",
            "--1",
            "1,2",
            "#",
            "\x00",
            "\ufeff0",
        ]
    ),
    st.text(max_size=8),
)
csv_line = st.one_of(
    st.lists(csv_cell, min_size=0, max_size=4).map(",".join),
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1.0, 1.0)).map(lambda p: f"{p[0]},{p[1]}"),
    st.text(max_size=20),
)
csv_text = st.one_of(
    st.lists(csv_line, max_size=30).map("\n".join),
    st.lists(st.tuples(st.floats(0, 100), st.floats(-0.1, 0.1)), min_size=2, max_size=30).map(
        lambda rows: "distance_m,height_m\n" + "\n".join(f"{i + s},{z}" for i, (s, z) in enumerate(rows))
    ),
    st.text(max_size=300),
)
_LINE_ERROR = re.compile(r":(\d+): ")
_EDITOR_LINES = re.compile(r"\r\n|\r|\n")


@settings(max_examples=CSV_EXAMPLES, **SETTINGS)
@given(text=csv_text, raw=st.booleans(), junk=st.binary(max_size=64))
def csv_property(tmp_path: Path, text: str, raw: bool, junk: bytes) -> None:
    count("csv")
    path = tmp_path / "road.csv"
    if raw:
        path.write_bytes(junk)
    else:
        path.write_text(text, encoding="utf-8", newline="")
    try:
        dist, height = read_profile_csv(path)
    except RoadError as err:
        message = str(err)
        assert message.startswith(str(path))
        match = _LINE_ERROR.search(message[len(str(path)) :][:20])
        if match is None:  # a whole-file problem: unreadable, or too few rows
            assert "cannot read" in message or "data rows" in message, message
        else:
            content = path.read_bytes().decode("utf-8")
            lines = _EDITOR_LINES.split(content)  # lines as an editor numbers them
            lineno = int(match.group(1))
            assert 1 <= lineno <= len(lines), message
            if " in " in message.split(";")[0]:  # a row quoted in the message is the row at that line
                assert quote(lines[lineno - 1].strip()) in message, (message, lines[lineno - 1])
        return
    assert len(dist) >= 2 and len(dist) == len(height)
    assert np.all(np.isfinite(dist)) and np.all(np.isfinite(height)) and np.all(np.diff(dist) > 0)
    try:
        road = CsvRoad(path=str(path))
    except RoadError:
        return  # a profile the road refuses (e.g. a slope it cannot drive) must say so clearly
    for t in (0.0, 0.5 * road.end_time, road.end_time):
        x, v = road.sample(t)
        assert math.isfinite(x) and math.isfinite(v), (t, x, v)
    knots = (dist - dist[0]) / road.speed  # every segment of the profile, not only three instants
    assert np.all(np.isfinite(road.velocity(knots))) and np.all(np.isfinite(road.displacement(knots)))


def test_csv_road_loader_gives_a_profile_or_a_road_error_with_its_line(tmp_path: Path) -> None:
    run("csv", csv_property, tmp_path)


# --------------------------------------------------------------------------------- YAML param loader


def _field_names(d: dict[str, Any]) -> list[str]:
    out = []
    for k, v in d.items():
        out.append(k)
        if isinstance(v, dict):
            out += _field_names(v)
    return out


KEYS = sorted(set(_field_names(to_dict(PlantParams()))))
scalar = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.integers(-(10**400), 10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=10),
    st.sampled_from(["lumped", "iso", "car", "1e3", ".nan"]),
)
key = st.one_of(
    st.sampled_from(KEYS), st.text(max_size=8), st.integers(-3, 3), st.booleans(), st.none(), st.floats(allow_nan=False)
)
document = st.recursive(
    scalar,
    lambda children: st.one_of(st.lists(children, max_size=4), st.dictionaries(key, children, max_size=6)),
    max_leaves=25,
)


def realistic(base: dict[str, Any], draw: st.DrawFn) -> dict[str, Any]:
    """The default parameters with some leaves replaced by hostile values."""
    out: dict[str, Any] = {}
    for k, v in base.items():
        if isinstance(v, dict):
            out[k] = realistic(v, draw) if draw(st.booleans()) else draw(document)
        elif draw(st.integers(0, 5)) == 0:
            out[k] = draw(scalar)
        elif draw(st.booleans()):
            out[k] = v
    return out


@st.composite
def yaml_text(draw: st.DrawFn) -> str:
    kind = draw(st.sampled_from(["document", "realistic", "text", "edge"]))
    if kind == "document":
        return yaml.safe_dump(draw(document))
    if kind == "realistic":
        return yaml.safe_dump(realistic(to_dict(PlantParams()), draw))
    if kind == "edge":
        return draw(
            st.sampled_from(
                [
                    "",
                    "~",
                    "[]",
                    "- 1",
                    "a: 2001-02-30",
                    "vehicle: 2001-02-30",
                    "integration: {substeps: 1e400}",
                    "integration: {substeps: .inf}",
                    "integration: {substeps: .nan}",
                    "vehicle: {m_s: 1e400}",
                    "vehicle: {m_s: 10000000000000000000000000000000000000000000000000000000000000000000000000000"
                    "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000"
                    "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000"
                    "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000}",
                    "1: 2",
                    "{? [1, 2] : 3}",
                    "&a [*a]",
                    "!!python/object:os.system 'true'",
                    "[" * 2000,
                    "vehicle: &v {m_s: 300.0}\nseat: *v",
                    "model: 2",
                    "model: [lumped]",
                    "%YAML 1.1\n---\na: b\n...\n--- c",
                ]
            )
        )
    return draw(st.text(max_size=200))


@settings(max_examples=YAML_EXAMPLES, **SETTINGS)
@given(text=yaml_text(), raw=st.booleans(), junk=st.binary(max_size=64))
def yaml_property(tmp_path: Path, text: str, raw: bool, junk: bytes) -> None:
    count("yaml")
    path = tmp_path / "params.yaml"
    if raw:
        path.write_bytes(junk)
    else:
        path.write_text(text, encoding="utf-8")
    try:
        params = load_params(path)
    except (ConfigFileError, ParameterError) as err:
        assert str(err)
        return
    assert isinstance(params, PlantParams)
    save_params(params, tmp_path / "again.yaml")  # what loads also saves and loads back equal
    assert load_params(tmp_path / "again.yaml") == params


def test_yaml_param_loader_gives_params_or_a_clear_error(tmp_path: Path) -> None:
    run("yaml", yaml_property, tmp_path)


# ============================================================ issue 15, round two: classes 3, 6, 7 and 9
# (paths from files, unreported corruption, output paths, hostile text; see test_hostile_input_b.py)

PATH_EXAMPLES = 150
CHUNK_FLIP_EXAMPLES = 150
COUNT_EXAMPLES = 100
OUTPUT_PATH_EXAMPLES = 120
HOSTILE_TEXT_EXAMPLES = 150


def _tree(root: Path) -> dict[str, bytes]:
    """Every entry under ``root``: file bytes, symlink targets, directories as empty."""
    out: dict[str, bytes] = {}
    for p in sorted(root.rglob("*")):
        out[str(p)] = os.readlink(p).encode() if p.is_symlink() else p.read_bytes() if p.is_file() else b"/"
    return out


@pytest.fixture(scope="module")
def path_sandbox(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``bag/`` (a sound bag with symlinks out of it) beside ``outside/`` (a damaged MCAP file and a text
    file that nothing may touch); each example works on a copy."""
    from tests.bag.bagdata import samples, write_samples

    root = tmp_path_factory.mktemp("paths")
    bag = write_samples(root / "bag", samples(40), chunk_size=512)
    (root / "outside").mkdir()
    data = (bag / "bag_0.mcap").read_bytes()
    (root / "outside" / "victim.mcap").write_bytes(data[: len(data) // 2])
    (root / "outside" / "secret.txt").write_text("do not touch\n")
    (bag / "link.mcap").symlink_to(root / "outside" / "victim.mcap")
    (bag / "link").symlink_to(root / "outside")
    return root


path_entry = st.one_of(
    st.sampled_from(
        [
            "../outside/victim.mcap",
            "..",
            ".",
            "",
            "/",
            "//outside",
            "~/x",
            "\x00",
            "link.mcap",
            "link/victim.mcap",
            "link/../bag_0.mcap",
            "bag_0.mcap",
            "./bag_0.mcap",
            "sub/x.mcap",
            "a/../../outside/victim.mcap",
        ]
    ),
    st.lists(st.sampled_from(["..", ".", "sub", "link", "outside", "victim.mcap", "bag_0.mcap", ""]), max_size=5).map(
        "/".join
    ),
    st.builds(lambda s: "/" + s, st.text(max_size=20)),
    st.text(max_size=30),
    st.one_of(st.integers(), st.none(), st.lists(st.text(max_size=3), max_size=2)),
)


@settings(max_examples=PATH_EXAMPLES, **SETTINGS)
@given(entries=st.lists(path_entry, min_size=1, max_size=4), absolute=st.booleans())
def confined_property(path_sandbox: Path, entries: list[Any], absolute: bool) -> None:
    from sava_ros.bag import export_csv, repair
    from sava_ros.bag.metadata import METADATA_FILE, ROOT_KEY

    count("paths")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        shutil.copytree(path_sandbox, root, symlinks=True, dirs_exist_ok=True)
        (root / "bag" / "link.mcap").unlink()
        (root / "bag" / "link.mcap").symlink_to(root / "outside" / "victim.mcap")
        (root / "bag" / "link").unlink()
        (root / "bag" / "link").symlink_to(root / "outside")
        if absolute:
            entries = [*entries, str(root / "outside" / "victim.mcap")]
        meta_file = root / "bag" / METADATA_FILE
        doc = yaml.safe_load(meta_file.read_text())
        doc[ROOT_KEY]["relative_file_paths"] = entries
        meta_file.write_text(yaml.safe_dump(doc))
        before = _tree(root / "outside")
        for action in (
            lambda: info(root / "bag"),
            lambda: repair(root / "bag"),
            lambda: export_csv(root / "bag", root / "csv"),
        ):
            try:
                action()
            except BagError as err:
                assert str(err)
        assert _tree(root / "outside") == before, entries


def test_paths_read_from_a_bag_never_leave_it(path_sandbox: Path) -> None:
    run("paths", confined_property, path_sandbox)


@pytest.fixture(scope="module")
def flip_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[tuple[int, int]], list[bytes]]:
    """A closed zstd bag (metadata.yaml, summary, CRCs), the byte ranges of its chunks' compressed records,
    and its messages' bytes."""
    from tests.bag.bagdata import samples, write_samples

    bag = write_samples(tmp_path_factory.mktemp("flip") / "f", samples(400), chunk_size=2048)
    file = bag / "f_0.mcap"
    data = file.read_bytes()
    summary = read_summary(file)
    assert summary is not None
    ranges = []
    for offset in summary.chunk_offsets:
        length = int.from_bytes(data[offset + 1 : offset + 9], "little")
        codec_len = int.from_bytes(data[offset + 37 : offset + 41], "little")
        ranges.append((offset + 41 + codec_len + 8, offset + 9 + length))
    return bag, ranges, [m.data for m in open_bag(bag).messages()]


@settings(max_examples=CHUNK_FLIP_EXAMPLES, **SETTINGS)
@given(chunk=st.floats(0.0, 1.0), where=st.floats(0.0, 1.0), bit=st.integers(0, 7))
def chunk_flip_property(
    flip_bag: tuple[Path, list[tuple[int, int]], list[bytes]], chunk: float, where: float, bit: int
) -> None:
    count("chunk flip")
    bag, ranges, original = flip_bag
    start, end = ranges[min(int(chunk * len(ranges)), len(ranges) - 1)]
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "f"
        shutil.copytree(bag, copy)
        data = bytearray((copy / "f_0.mcap").read_bytes())
        data[min(start + int(where * (end - start)), end - 1)] ^= 1 << bit
        (copy / "f_0.mcap").write_bytes(bytes(data))
        result = info(copy)
        read = [m.data for m in open_bag(copy).messages(strict=False)]
        if read == original:  # a bit the decoder ignores (e.g. the zstd window size): nothing is wrong
            count("chunk flip harmless")
            return
        assert any(p.file == "f_0.mcap" and p.kind == "corrupt" for p in result.problems), result.problems
        assert result.message_count == len(read)  # the counts are what the file really holds


def test_a_flipped_chunk_bit_is_reported_or_harmless(flip_bag: tuple[Path, list[tuple[int, int]], list[bytes]]) -> None:
    tried["chunk flip harmless"] = 0
    run("chunk flip", chunk_flip_property, flip_bag)
    harmless = tried["chunk flip harmless"]
    print(f"chunk flip: {tried['chunk flip'] - harmless} reported as corrupt, {harmless} changed no message")


@settings(max_examples=COUNT_EXAMPLES, **SETTINGS)
@given(deltas=st.lists(st.integers(-5, 5), min_size=5, max_size=5))
def count_property(flip_bag: tuple[Path, list[tuple[int, int]], list[bytes]], deltas: list[int]) -> None:
    from sava_ros.bag.metadata import METADATA_FILE, ROOT_KEY

    count("counts")
    bag = flip_bag[0]
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "f"
        shutil.copytree(bag, copy)
        doc = yaml.safe_load((copy / METADATA_FILE).read_text())
        meta = doc[ROOT_KEY]
        meta["message_count"] = max(0, meta["message_count"] + deltas[0])
        for topic, delta in zip(meta["topics_with_message_count"], deltas[1:], strict=False):
            topic["message_count"] = max(0, topic["message_count"] + delta)
        (copy / METADATA_FILE).write_text(yaml.safe_dump(doc))
        result = info(copy)
        changed = meta["message_count"] != 400 or any(
            t["message_count"] != 100 for t in meta["topics_with_message_count"]
        )
        assert result.message_count == 400
        assert any("contradict" in p.detail for p in result.problems) == changed, (deltas, result.problems)


def test_metadata_counts_that_contradict_the_files_are_reported(
    flip_bag: tuple[Path, list[tuple[int, int]], list[bytes]],
) -> None:
    run("counts", count_property, flip_bag)


#: Commands that write, each failing before any work on a bad output: argv before the path, flag, suffix.
OUTPUT_COMMANDS = {
    "simulate": (["simulate", "--duration", "0.05"], "--out", ".csv"),
    "tune": (["tune", "--model", "lumped", "--maxiter", "1", "--popsize", "2"], "--out", ".yaml"),
    "sweep": (["sweep", "config/sweeps/sweep_example.yaml", "--no-progress"], "--out", ""),
    "reproduce": (["reproduce", "--quick", "--no-progress"], "--out", ""),
    "graph": (["graph", "--duration", "0.1"], "--bag", ""),
    "bag export": (["bag", "export", "BAG"], "--csv", ""),
    "analyze": (["analyze", "BAG"], "--out", ""),
}
component = st.text(
    st.characters(blacklist_characters="/\x00", blacklist_categories=("Cs",)), min_size=1, max_size=8
).filter(lambda c: c not in (".", ".."))


@pytest.fixture(scope="module")
def output_sandbox(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A sandbox with a file, a directory and a read-only directory (or /sys, which root cannot write
    either), and a small bag to export or analyse."""
    from tests.replay.bags import run as sim_run
    from tests.replay.bags import write_run_bag

    root = tmp_path_factory.mktemp("outputs")
    bag = write_run_bag(root / "bag", sim_run(duration=0.1))
    sandbox = root / "sandbox"
    sandbox.mkdir()
    (sandbox / "afile").write_text("keep\n")
    (sandbox / "adir").mkdir()
    return sandbox, bag


def _read_only(sandbox: Path) -> Path:
    ro = sandbox / "ro"
    if not ro.exists():
        ro.mkdir()
        ro.chmod(0o555)
    return ro if not os.access(ro, os.W_OK) else Path("/sys")


@settings(max_examples=OUTPUT_PATH_EXAMPLES, **SETTINGS)
@given(
    command=st.sampled_from(sorted(OUTPUT_COMMANDS)),
    base=st.sampled_from(["afile", "adir", "/dev/null", "ro"]),
    extra=st.lists(component, max_size=2),
)
def output_path_property(
    output_sandbox: tuple[Path, Path], capsys: pytest.CaptureFixture[str], command: str, base: str, extra: list[str]
) -> None:
    from sava_ros.cli.main import main

    sandbox, bag = output_sandbox
    argv, flag, suffix = OUTPUT_COMMANDS[command]
    root = {"afile": sandbox / "afile", "adir": sandbox / "adir", "/dev/null": Path("/dev/null")}.get(
        base
    ) or _read_only(sandbox)
    if base == "adir" and (extra or not suffix):
        return  # a path inside a writable directory is a good output
    if base == "afile" and suffix and not extra:
        return  # overwriting a file is what a file output does
    path = root.joinpath(*extra[:-1], extra[-1] + suffix) if extra else root
    count("output paths")
    before = _tree(sandbox)
    capsys.readouterr()
    code = main([a if a != "BAG" else str(bag) for a in argv] + [flag, str(path)])
    err = capsys.readouterr().err
    lines = [line for line in err.split("\n") if line.strip()]  # a name may hold \x1e, \x85...: not a line break
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f"sava {command.split()[0]}: error: "), (path, err)
    assert "Traceback" not in err and _tree(sandbox) == before


def test_a_bad_output_path_is_one_line_and_exit_2_for_every_command(
    output_sandbox: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run("output paths", output_path_property, output_sandbox, capsys)


hostile_text = st.one_of(
    st.text(max_size=300),
    st.builds(lambda c, n: c * n, st.text(min_size=1, max_size=3), st.integers(1_000, 400_000)),
    st.sampled_from(["\n[ERROR] forged", "\r\x1b[2J", "\u202e" * 5000, "x" * 1_000_000]),
)


@settings(max_examples=HOSTILE_TEXT_EXAMPLES, **SETTINGS)
@given(text=hostile_text)
def hostile_text_property(capsys: pytest.CaptureFixture[str], text: str) -> None:
    from sava_ros.cli.main import main
    from sava_ros.files import LINE_LIMIT

    count("hostile text")
    guard = CommandGuard(PARAMS, command_timeout=0.05)
    guard.submit_command(JointArrays((text, "valve_seat"), np.ones(2), np.zeros(0), np.zeros(0), 0), 0.0)
    assert len(guard.status(0.0).last_reason) < LINE_LIMIT
    capsys.readouterr()
    text = text.replace("\x00", "")  # a command line cannot hold NUL
    for argv in (
        ["simulate", f"--road={text}", "--duration", "0.01", "--out", "/dev/null/x.csv"],
        ["simulate", f"--road={text}", "--duration", "0.01", "--no-progress"],
        ["simulate", f"--params={text}", "--duration", "0.01"],
    ):
        assert main(argv) == 2
    lines = capsys.readouterr().err.split("\n")
    assert all(len(line) <= LINE_LIMIT + 60 for line in lines), max(map(len, lines))


def test_hostile_names_are_bounded_wherever_they_are_printed(capsys: pytest.CaptureFixture[str]) -> None:
    run("hostile text", hostile_text_property, capsys)


# ------------------------------------------- issue 15 classes 1 and 4: partial files, unbounded reads

PARTIAL_EXAMPLES = 300
HOSTILE_YAML_EXAMPLES = 100
#: Python memory one hostile file may take [bytes]: a document just under the node limit builds ~18 MiB of
#: objects; an expanded bomb takes gigabytes.
HOSTILE_PEAK_BYTES = 64 * 2**20
#: No loader may take this long on a hostile file [s]: they answer in milliseconds (under 0.5 s with
#: tracemalloc on), a bomb took minutes; generous for a loaded CI machine.
HOSTILE_TIMEOUT_S = 20.0


def _leaves(d: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    out: list[tuple[tuple[str, ...], Any]] = []
    for k, v in d.items():
        out += _leaves(v, (*prefix, k)) if isinstance(v, dict) else [((*prefix, k), v)]
    return out


def _nested(items: list[tuple[tuple[str, ...], Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for path, value in items:
        node = out
        for k in path[:-1]:
            node = node.setdefault(k, {})
        node[path[-1]] = value
    return out


#: Every field of every section of the plant parameters (the model's defaults are the same fields).
LEAVES = [path for path, _ in _leaves(to_dict(PlantParams())) if path != ("model",)]


@settings(max_examples=PARTIAL_EXAMPLES, **SETTINGS)
@given(
    model=st.sampled_from([None, "lumped", "iso"]),
    repeated=st.lists(st.sampled_from(LEAVES), min_size=1, max_size=8, unique=True),
    changed=st.sampled_from(LEAVES),
    factor=st.sampled_from([1.25, 0.8]),
)
def partial_property(
    tmp_path: Path, model: str | None, repeated: list[tuple[str, ...]], changed: Any, factor: float
) -> None:
    """A file repeating any defaults changes nothing; one changed field changes exactly that field."""
    count("partial")
    default = PlantParams.default(model or "lumped")
    values = dict(_leaves(to_dict(default)))
    items = [(p, values[p]) for p in repeated] + ([(("model",), model)] if model else [])
    path = tmp_path / "partial.yaml"
    path.write_text(yaml.safe_dump(_nested(items)), encoding="utf-8")
    assert load_params(path) == default
    new = values[changed] * factor if not isinstance(values[changed], str) else values[changed]
    if isinstance(values[changed], int):
        new = values[changed] + 1
    items = [(p, v) for p, v in items if p != changed] + [(changed, new)]
    path.write_text(yaml.safe_dump(_nested(items)), encoding="utf-8")
    try:
        got = dict(_leaves(to_dict(load_params(path))))
    except ParameterError:  # the changed value is outside the field's range (e.g. C_d 0.842 * 1.25 > 1)
        return
    assert {p for p in got if got[p] != values[p]} <= {changed}
    assert got[changed] == new


def test_a_partial_parameter_file_merges_onto_its_sections_defaults(tmp_path: Path) -> None:
    run("partial", partial_property, tmp_path)


@st.composite
def hostile_yaml(draw: st.DrawFn) -> str:
    """Alias bombs of any depth and fan-out, deep nesting, long scalars, many nodes, anchors in odd places."""
    kind = draw(st.sampled_from(["bomb", "nested", "long", "many", "anchors"]))
    if kind == "bomb":
        levels, fan = draw(st.integers(1, 14)), draw(st.integers(2, 16))
        lines = ["l0: &l0 [" + ", ".join(['"lol"'] * fan) + "]"]
        lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * fan) + "]" for i in range(1, levels)]
        if draw(st.booleans()):  # the bomb inside a real section
            lines = ["vehicle:", *("  " + line for line in lines)]
        return "\n".join(lines) + "\n"
    if kind == "nested":
        depth = draw(st.integers(10, 50_000))
        return draw(st.sampled_from(["[", "{a: ", "- "])) * depth
    if kind == "long":
        return "vehicle: {m_s: '" + "x" * draw(st.integers(1_000, 3_000_000)) + "'}\n"
    if kind == "many":
        return "[" + "0, " * draw(st.integers(40_000, 200_000)) + "0]\n"
    return draw(st.text(alphabet="&*ab: []{}-\n!", max_size=80))


def _loaders() -> list[tuple[Any, tuple[type[Exception], ...]]]:
    from sava_ros.bag.errors import BagError
    from sava_ros.bag.metadata import read_metadata_file
    from sava_ros.control.lyapunov import LyapunovGains
    from sava_ros.errors import StudyError
    from sava_ros.studies.spec import load_spec

    return [
        (load_params, (ConfigFileError, ParameterError)),
        (load_spec, (StudyError,)),
        (LyapunovGains.load, (ConfigFileError, ValueError)),
        (lambda p: read_metadata_file(p.parent), (BagError,)),
    ]


@settings(max_examples=HOSTILE_YAML_EXAMPLES, **SETTINGS)
@given(text=hostile_yaml())
def hostile_yaml_property(tmp_path: Path, text: str) -> None:
    """Every YAML loader answers a hostile file with its own one-line error (or a value), at once, in
    bounded memory; a message never quotes more than a bounded part of the file."""
    count("hostile yaml")
    path = tmp_path / "metadata.yaml"  # the name read_metadata_file reads
    path.write_text(text, encoding="utf-8")
    for i, (load, errors) in enumerate(_loaders()):
        if i == 0:  # memory of one loader (tracemalloc slows parsing several times): they share the reader
            tracemalloc.start()
        try:
            with time_limit(HOSTILE_TIMEOUT_S):
                load(path)
        except errors as err:
            message = str(err)
            assert "\n" not in message and len(message) < 1000, message[:2000]
        finally:
            if i == 0:
                _, peak = tracemalloc.get_traced_memory()
                tracemalloc.stop()
                assert peak < HOSTILE_PEAK_BYTES + 3 * len(text), peak


def test_hostile_yaml_is_refused_at_once_by_every_loader(tmp_path: Path) -> None:
    run("hostile yaml", hostile_yaml_property, tmp_path)


# ------------------------------------------------------------- issue 15 class 5: edge values of time

TIME_OPTION_EXAMPLES = 300
STAMP_EXAMPLES = 300


def _time_options() -> list[tuple[list[str], Any]]:
    """(argv prefix, action) of every ``sava`` option whose value is checked against a field's range."""
    import argparse

    from sava_ros.cli.main import build_parser
    from sava_ros.cli.options import FieldType

    out: list[tuple[list[str], Any]] = []

    def walk(parser: argparse.ArgumentParser, path: list[str]) -> None:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, [*path, name])
            elif action.option_strings and isinstance(action.type, FieldType):
                # a placeholder for each required positional (a bag path, a topic name)
                positionals = [
                    "bag.mcap" if a.dest == "path" else "x"
                    for a in parser._actions
                    if not a.option_strings and not isinstance(a, argparse._SubParsersAction) and a.nargs != "?"
                ]
                out.append(([*path, *positionals], action))

    walk(build_parser(), [])
    return out


TIME_OPTIONS = _time_options()
time_text = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**30), 10**30).map(str),
    st.sampled_from(["1e308", "-1e308", "1e-320", "5e-324", "0", "-0", "1e9", "3600", "3600.0001", "nan", "inf"]),
    st.sampled_from(["0.0001", "0.001", "1e-6", "0.999e-6", "1000", "1000.5", "1e5", "100000.1"]),
    st.text(max_size=12),
)


@settings(max_examples=TIME_OPTION_EXAMPLES, **SETTINGS)
@given(option=st.sampled_from(TIME_OPTIONS), text=time_text)
def time_option_property(option: tuple[list[str], Any], text: str) -> None:
    """Any value of any time-like option parses to a value inside its field's range, or argparse refuses it
    (exit 2, one error line) before the command starts."""
    import contextlib
    import io

    from sava_ros.cli.main import build_parser

    count("time options")
    argv, action = option
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            args = build_parser().parse_args([*argv, f"{action.option_strings[0]}={text}"])
    except SystemExit as exited:
        assert exited.code == 2
        last = err.getvalue().strip().splitlines()[-1]
        assert "error: argument " + action.option_strings[0] in last and len(last) < 300, last
        return
    value = getattr(args, action.dest)
    lo, hi = action.type.bounds
    assert math.isfinite(value) and (lo is None or lo <= value) and (hi is None or value <= hi), (argv, value)


def test_time_like_options_accept_only_their_range() -> None:
    assert len(TIME_OPTIONS) >= 10
    run("time options", time_option_property)


@settings(max_examples=STAMP_EXAMPLES, **SETTINGS)
@given(
    now=st.floats(0.0, 4e9),
    ahead=st.one_of(st.floats(-10.0, 10.0), st.floats(allow_nan=True, allow_infinity=False), st.just(0.05)),
)
def stamp_property(now: float, ahead: float) -> None:
    """A command stamped ``ahead`` seconds after the receiver's clock is accepted iff ahead <= tolerance;
    no latency below -tolerance ever reaches the statistics."""
    from sava_ros.sim.loops import PlantLoop
    from sava_ros.timebase import FUTURE_STAMP_TOLERANCE_S, ns_from_s

    count("stamps")
    loop = PlantLoop(PARAMS, mode="realtime", duration=1.0, command_timeout=0.05)
    stamp = now + ahead
    if not math.isfinite(stamp) or abs(stamp) > 9e9:  # beyond an int64 ns stamp: cannot be on the wire
        return
    stamp_ns = ns_from_s(stamp)
    accepted = loop.offer_areas(np.array(hyd.passive_areas(PARAMS)), stamp_ns, now)
    assert accepted == (stamp_ns / 1e9 - now <= FUTURE_STAMP_TOLERANCE_S)
    lat = loop.latency.percentiles()
    assert loop.latency.count == 0 or lat["max"] >= -FUTURE_STAMP_TOLERANCE_S - 1e-6


def test_future_stamped_commands_are_refused_and_kept_out_of_the_latency() -> None:
    run("stamps", stamp_property)
