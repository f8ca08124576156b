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
import re
import signal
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
from sava_ros.contract import VALVE_ENTRIES, JointArrays
from sava_ros.errors import BagError, ConfigFileError, ParameterError, RoadError
from sava_ros.files import shorten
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
                assert shorten(lines[lineno - 1].strip()) in message, (message, lines[lineno - 1])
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
                needs_path = any(a.dest == "path" for a in parser._actions)
                out.append(([*path, *(["bag.mcap"] if needs_path else [])], action))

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
