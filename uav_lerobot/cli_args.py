"""Command-line spelling shared by the project's draccus CLIs."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import re
import sys
import types
import typing
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path

#: What an optional text option is given to mean ``None`` (draccus's spelling).
NULL = "null"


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


def verbatim_values(
    argv: Sequence[str], names: Collection[str], nullable: Collection[str] = ()
) -> list[str]:
    """``argv`` with the values of the options in ``names`` (``--name=value`` or ``--name
    value``) quoted, so that draccus, which reads every value as YAML, keeps them as typed:
    unquoted, YAML reads ``off``, ``no`` or ``on`` as a boolean (a str field gets ``"False"``),
    ``0123`` as an octal number, ``1:30`` as 90 and ``a: b`` as a mapping. The options in
    ``nullable`` keep ``null`` unquoted, draccus's way of saying ``None``."""
    out = list(argv)
    for i, arg in enumerate(out):
        name, eq, value = arg.partition("=")
        if not name.startswith("--") or name[2:] not in names:
            continue
        at = i if eq else i + 1
        if not eq and (at >= len(out) or out[at].startswith("--")):
            continue  # an option without a value: draccus reports it
        value = value if eq else out[at]
        if value == NULL and name[2:] in nullable:
            continue
        quoted = json.dumps(value, ensure_ascii=False)
        out[at] = f"{name}={quoted}" if eq else quoted
    return out


def _text_options(kind: object) -> tuple[bool, bool]:
    """(whether an annotation is ``str`` or ``Path``, possibly optional; whether optional)."""
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        members = set(typing.get_args(kind))
        optional = type(None) in members
        members.discard(type(None))
    else:
        members, optional = {kind}, False
    return bool(members) and members <= {str, Path}, optional


def text_fields(config_class: type, prefix: str = "") -> tuple[set[str], set[str]]:
    """The dotted option names of a draccus config's ``str`` and ``Path`` fields (nested
    dataclasses walked), and the optional ones among them."""
    names: set[str] = set()
    nullable: set[str] = set()
    hints = typing.get_type_hints(config_class)
    for field in dataclasses.fields(config_class):
        kind = hints[field.name]
        if dataclasses.is_dataclass(kind):
            inner, inner_nullable = text_fields(kind, f"{prefix}{field.name}.")
            names |= inner
            nullable |= inner_nullable
            continue
        is_text, optional = _text_options(kind)
        if is_text:
            names.add(prefix + field.name)
            if optional:
                nullable.add(prefix + field.name)
    return names, nullable


def config_error(err: Exception) -> str:
    """One line saying which flag of a failed ``draccus.parse`` is wrong and how: the value
    that did not decode, the check of a config's ``__post_init__`` that refused it, or a flag
    given a value where it names a group of flags."""
    from draccus.utils import DecodingError, ParsingError

    cause = err.__cause__
    if isinstance(err, DecodingError):
        if isinstance(cause, DecodingError):  # a union type: the member that came closest
            err, cause = cause, cause.__cause__
        text = str(err)
        flag = re.match(r"`([^`]+)`: ", text)
        if flag is None:
            return text.splitlines()[0]
        name = flag.group(1)
        if cause is not None and not isinstance(cause, ValueError):  # a section given a value
            value = re.search(r"value='([^']*)'", text)
            given = f"={value.group(1)}" if value else ""
            return f"--{name}{given}: --{name} is a group of flags, give --{name}.<flag>=VALUE"
        return f"--{name}: {text[flag.end() :].splitlines()[0]}"
    if isinstance(err, ParsingError) and isinstance(cause, ValueError):
        return str(cause)
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def section_help(text: str, sections: Mapping[str, str]) -> str:
    """draccus's ``--help`` with the line it writes for a section flag (``--shield str  Config
    file for shield``, twice) said once, and said as what it is: ``sections[name]`` or "the
    --name.* flags from a YAML file"."""
    out: list[str] = []
    for line in text.splitlines(keepends=True):
        found = re.search(r"Config file for (\S+)", line)
        if found is None:
            out.append(line)
            continue
        name = found.group(1)
        said = sections.get(name, f"the --{name}.* flags from a YAML file")
        line = line.replace(found.group(0), said)
        if line not in out:
            out.append(line)
    return "".join(out)


def parse_config[Config](
    config_class: type[Config],
    args: Sequence[str],
    prog: str | None = None,
    config_path: Path | None = None,
    sections: Mapping[str, str] | None = None,
) -> Config:
    """``draccus.parse`` of ``args`` with option names underscored (:func:`underscore_flags`)
    and every text option's value kept as written (:func:`verbatim_values`): a task, path or
    scene list reaches its ``str``/``Path`` field unchanged, never read as a YAML boolean,
    number or mapping. ``null`` still unsets an optional one.

    A value that does not parse, or that a config's checks refuse, ends the program like an
    unknown flag does: ``PROG: error: <what is wrong>`` on stderr, exit status 2. ``--help``
    describes a section flag (``--shield``) by ``sections`` (:func:`section_help`)."""
    import draccus
    from draccus.utils import ParsingError

    names, nullable = text_fields(config_class)
    argv = verbatim_values(underscore_flags(args), names, nullable)
    if "-h" in argv or "--help" in argv:
        shown = io.StringIO()
        with contextlib.redirect_stdout(shown):
            try:
                draccus.parse(config_class, config_path=config_path, args=argv, prog=prog)
            except SystemExit as done:
                status = done.code
            else:
                status = 0
        print(section_help(shown.getvalue(), sections or {}), end="")
        raise SystemExit(status)
    try:
        return draccus.parse(config_class, config_path=config_path, args=argv, prog=prog)
    except (ParsingError, ValueError) as err:
        name = prog or Path(sys.argv[0]).name
        print(f"{name}: error: {config_error(err)}", file=sys.stderr)
        raise SystemExit(2) from None
