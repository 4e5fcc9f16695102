"""The package's import graph: lower layers never import higher ones."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "uav_lerobot"

#: (sub-package, packages it must never import, even for type checking).
FORBIDDEN = [
    ("envs", ("uav_lerobot.experts",)),
    ("sim", ("uav_lerobot.envs", "uav_lerobot.experts")),
    ("mapping", ("uav_lerobot.envs", "uav_lerobot.experts")),
    ("scenes", ("uav_lerobot.envs", "uav_lerobot.experts")),
]


def imported_modules(source: str, package: str) -> set[str]:
    """Every module that ``source``, a module of ``package``, imports, absolute or relative
    (resolved against ``package``), type-checking imports included."""
    tree = ast.parse(source)
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                prefix = ".".join(parts[: len(parts) - node.level + 1])
                base = f"{prefix}.{base}" if base else prefix
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def _offenders(folder: Path, forbidden: tuple[str, ...]) -> list[str]:
    """``file imports module`` for every import under ``folder`` of a ``forbidden`` package."""
    out = []
    for path in sorted(folder.rglob("*.py")):
        package = ".".join(path.relative_to(PACKAGE.parent).parts[:-1])
        for module in sorted(imported_modules(path.read_text(), package)):
            if any(module == f or module.startswith(f + ".") for f in forbidden):
                out.append(f"{path.relative_to(PACKAGE.parent)} imports {module}")
    return out


@pytest.mark.parametrize(("layer", "forbidden"), FORBIDDEN)
def test_a_layer_imports_nothing_above_it(layer: str, forbidden: tuple[str, ...]) -> None:
    offenders = _offenders(PACKAGE / layer, forbidden)
    assert not offenders, "\n".join(offenders)


def test_the_library_never_imports_the_lab() -> None:
    offenders = _offenders(PACKAGE, ("lab",))
    assert not offenders, "\n".join(offenders)


def test_the_graph_reader_sees_both_spellings_of_an_import() -> None:
    """The check is not vacuous: relative and absolute imports of experts from envs count."""
    source = "from ..experts import shield\nimport uav_lerobot.experts.frontier\n"
    found = imported_modules(source, "uav_lerobot.envs")
    assert {"uav_lerobot.experts.shield", "uav_lerobot.experts.frontier"} <= found
    assert imported_modules("from . import rewards\n", "uav_lerobot.envs") >= {
        "uav_lerobot.envs.rewards"
    }
