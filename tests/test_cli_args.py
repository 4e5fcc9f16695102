"""The command-line helpers shared by the project's draccus CLIs (uav_lerobot/cli_args.py)."""

from dataclasses import dataclass, field
from pathlib import Path

import draccus
import pytest

from uav_lerobot.cli_args import (
    comma_list,
    parse_config,
    text_fields,
    underscore_flags,
    verbatim_values,
)


@dataclass
class _Grid:
    rooms: str = "0"
    scenes: str = "tiny"


@dataclass
class _Inner:
    path: str | None = None
    device: str = "cpu"
    lr: float | None = None


@dataclass
class _Config:
    task: str = "explore"
    output_dir: Path = Path("out")
    root: Path | None = None
    starts: int | None = None
    episodes: int = 1
    resume: bool = False
    dims: tuple[int, ...] = (8,)
    policy: _Inner = field(default_factory=_Inner)


#: Values YAML would not read as the text they are (and what draccus made of them unquoted).
AWKWARD = ["off", "yes", "0123", "1:30", "Explore the floor: find rooms", "2026-12-23", "a #b"]


def test_underscore_flags_rename_options_and_leave_values_alone() -> None:
    assert underscore_flags(["--repo-id=a-b", "x-y", "--"]) == ["--repo_id=a-b", "x-y", "--"]


def test_comma_lists_drop_blanks() -> None:
    assert comma_list("a, b,,c") == ["a", "b", "c"]
    assert comma_list(None) == comma_list("") == []


@pytest.mark.parametrize("value", ["off", "no", "on", "0,0.15", "off,0", "1e-3"])
@pytest.mark.parametrize("spaced", [False, True])
def test_verbatim_values_reach_a_str_field_as_typed(value: str, spaced: bool) -> None:
    argv = ["--rooms", value] if spaced else [f"--rooms={value}"]
    cfg = draccus.parse(_Grid, args=verbatim_values([*argv, "--scenes=off"], {"rooms"}))
    assert cfg.rooms == value
    assert cfg.scenes == "False"  # what draccus makes of an unquoted "off"


def test_verbatim_values_leave_other_arguments_alone() -> None:
    argv = ["--scenes=on", "--rooms"]  # a trailing option without a value stays as it is
    assert verbatim_values(argv, {"rooms"}) == argv


def test_text_fields_are_the_str_and_path_ones_nested_included() -> None:
    names, nullable = text_fields(_Config)
    assert names == {"task", "output_dir", "root", "policy.path", "policy.device"}
    assert nullable == {"root", "policy.path"}


@pytest.mark.parametrize("value", AWKWARD)
@pytest.mark.parametrize("spaced", [False, True])
def test_parse_config_keeps_text_values_as_written(value: str, spaced: bool) -> None:
    def flag(name: str) -> list[str]:
        return [f"--{name}", value] if spaced else [f"--{name}={value}"]

    args = [*flag("task"), *flag("output-dir"), *flag("root"), *flag("policy.path")]
    cfg = parse_config(_Config, args)
    assert cfg.task == value and cfg.policy.path == value
    assert cfg.output_dir == Path(value) and cfg.root == Path(value)


def test_parse_config_leaves_other_values_to_yaml_and_null_unsets() -> None:
    cfg = parse_config(
        _Config,
        ["--root=null", "--policy.path=null", "--task=null", "--starts=1_000", "--resume=yes"],
    )
    assert cfg.root is None and cfg.policy.path is None
    assert cfg.task == "null"  # not optional: the word itself
    assert cfg.starts == 1000 and cfg.resume is True
    cfg = parse_config(_Config, ["--dims=[4,4]", "--policy.lr=3e-4", "--episodes", "2"])
    assert cfg.dims == (4, 4) and cfg.policy.lr == pytest.approx(3e-4) and cfg.episodes == 2


def test_unquoted_draccus_would_have_changed_them() -> None:
    """What parse_config guards against (if draccus ever stops doing this, drop the quoting)."""
    cfg = draccus.parse(_Config, args=["--task=Explore the floor: find rooms"])
    assert cfg.task == "{'Explore the floor': 'find rooms'}"
    assert draccus.parse(_Config, args=["--task=0123"]).task == "83"
    assert draccus.parse(_Config, args=["--task=off"]).task == "False"
