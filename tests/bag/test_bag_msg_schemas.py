"""msg_schemas/ matches the installed definitions, and full texts are built the way rosbag2 builds them."""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import get_types_from_msg

from sava_ros.bag.errors import BagSchemaError
from sava_ros.bag.msgdefs import (
    DELIMITER,
    SCHEMA_DIR,
    checked_in_types,
    full_text,
    installed_msg_text,
    installed_schema,
    load_schema,
    msg_dependencies,
    share_dir,
    write_schemas,
)
from sava_ros.contract import ALL_TOPICS

CONTRACT_TYPES = sorted({t.type for t in ALL_TOPICS})


def test_every_contract_type_is_checked_in() -> None:
    assert checked_in_types() == CONTRACT_TYPES


@pytest.mark.parametrize("type_name", CONTRACT_TYPES)
def test_checked_in_schema_has_not_drifted(type_name: str) -> None:
    checked_in, installed = load_schema(type_name), installed_schema(type_name)
    assert checked_in.text == installed.text, f"regenerate msg_schemas with scripts/gen_msg_schemas.py ({type_name})"
    assert checked_in.type_hash == installed.type_hash


@pytest.mark.parametrize("type_name", CONTRACT_TYPES)
def test_type_hash_matches_rosbags_computation(type_name: str) -> None:
    # RIHS01 computed independently (rosbags, from its Jazzy type store) agrees with the installed JSON.
    assert load_schema(type_name).type_hash == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name)


def test_regeneration_reproduces_the_checked_in_files(tmp_path: Path) -> None:
    write_schemas([installed_schema(t) for t in CONTRACT_TYPES], directory=tmp_path)
    for path in tmp_path.rglob("*"):
        if path.is_file():
            assert path.read_bytes() == (SCHEMA_DIR / path.relative_to(tmp_path)).read_bytes(), path


def test_joint_state_text_layout() -> None:
    text = load_schema("sensor_msgs/msg/JointState").text
    own = (share_dir("sensor_msgs") / "msg" / "JointState.msg").read_text()
    assert text.startswith(own)
    sections = text[len(own) :].split("\n" + DELIMITER)
    assert sections[0] == ""
    assert [s.splitlines()[0] for s in sections[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    # and the text defines every type it references (rosbags parses each section)
    for section in sections[1:]:
        name, _, body = section.partition("\n")
        assert get_types_from_msg(body, name.removeprefix("MSG: ").replace("/", "/msg/"))


def fake_share(root: Path, files: dict[str, str]) -> list[Path]:
    """A minimal install prefix holding the given ``pkg/Type`` .msg files."""
    for name, text in files.items():
        pkg, msg = name.split("/")
        (root / "share" / pkg / "msg").mkdir(parents=True, exist_ok=True)
        (root / "share" / pkg / "msg" / f"{msg}.msg").write_text(text)
        index = root / "share" / "ament_index" / "resource_index" / "packages"
        index.mkdir(parents=True, exist_ok=True)
        (index / pkg).touch()
    return [root]


def test_full_text_matches_rosbag2_test_case(tmp_path: Path) -> None:
    # rosbag2_cpp/test/rosbag2_cpp/test_local_message_definition_source.cpp, can_find_msg_deps
    prefixes = fake_share(
        tmp_path,
        {
            "rosbag2_test_msgdefs/ComplexMsg": "rosbag2_test_msgdefs/BasicMsg b\n",
            "rosbag2_test_msgdefs/BasicMsg": "float32 c\n",
        },
    )
    text = full_text("rosbag2_test_msgdefs/ComplexMsg", lambda p, n: installed_msg_text(p, n, prefixes=prefixes))
    assert text == (
        "rosbag2_test_msgdefs/BasicMsg b\n"
        "\n"
        "================================================================================\n"
        "MSG: rosbag2_test_msgdefs/BasicMsg\n"
        "float32 c\n"
    )


def test_dependencies_are_sorted_unique_and_emitted_once() -> None:
    files = {
        "p/Top": "# comment with Fake words\nB[] bs\nq/A a  # trailing\nuint8 X=1\nstring s\nB other\n",
        "p/B": "q/A a\n",
        "q/A": "int32 v\n",
    }
    assert msg_dependencies(files["p/Top"], "p") == ["p/B", "q/A"]
    text = full_text("p/msg/Top", lambda pkg, name: files[f"{pkg}/{name}"])
    assert text.count("MSG: q/A") == 1 and text.index("MSG: p/B") < text.index("MSG: q/A")


def test_unknown_and_malformed_types_raise() -> None:
    with pytest.raises(BagSchemaError, match="no checked-in schema"):
        load_schema("sensor_msgs/msg/Image")
    with pytest.raises(BagSchemaError, match="pkg/msg/Type"):
        load_schema("JointState")
    with pytest.raises(BagSchemaError, match="not installed"):
        share_dir("no_such_msgs", prefixes=[Path("/nonexistent")])
