"""Command-line spelling shared by the project's draccus CLIs."""

from __future__ import annotations

import json
from collections.abc import Collection, Sequence


def underscore_flag(arg: str) -> str:
    """``--repo-id=a-b`` -> ``--repo_id=a-b``: dashes in an option's name become draccus's
    underscores; values and positional arguments are left alone."""
    if not arg.startswith("--") or arg == "--":
        return arg
    name, eq, value = arg[2:].partition("=")
    return "--" + name.replace("-", "_") + eq + value


def underscore_flags(argv: Sequence[str]) -> list[str]:
    """:func:`underscore_flag` of every argument."""
    return [underscore_flag(a) for a in argv]


def comma_list(value: str | None) -> list[str]:
    """``"a, b,,c"`` -> ``["a", "b", "c"]``: the items of a comma-separated flag value, blanks
    dropped (``None`` or ``""``: none)."""
    return [v.strip() for v in (value or "").split(",") if v.strip()]


def verbatim_values(argv: Sequence[str], names: Collection[str]) -> list[str]:
    """``argv`` with the values of the options in ``names`` (``--name=value`` or ``--name
    value``) quoted, so that draccus, which reads every value as YAML, keeps them as typed:
    unquoted, YAML reads ``off``, ``no`` or ``on`` as a boolean and a str field gets ``"False"``."""
    out = list(argv)
    for i, arg in enumerate(out):
        name, eq, value = arg.partition("=")
        if not name.startswith("--") or name[2:] not in names:
            continue
        if eq:
            out[i] = f"{name}={json.dumps(value)}"
        elif i + 1 < len(out) and not out[i + 1].startswith("--"):
            out[i + 1] = json.dumps(out[i + 1])
    return out
