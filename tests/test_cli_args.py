"""The command-line helpers shared by the project's draccus CLIs (uav_lerobot/cli_args.py)."""

from dataclasses import dataclass

import draccus
import pytest

from uav_lerobot.cli_args import comma_list, underscore_flags, verbatim_values


@dataclass
class _Grid:
    rooms: str = "0"
    scenes: str = "tiny"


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
