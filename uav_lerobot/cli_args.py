"""Command-line spelling shared by the project's draccus CLIs."""

from __future__ import annotations

from collections.abc import Sequence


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
