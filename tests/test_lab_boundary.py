"""The lab boundary: the library and its two LeRobot plugins never import the lab (``lab/``)."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LIBRARY = [
    REPO / "uav_lerobot",
    REPO / "envs/lerobot_env_uav",
    REPO / "policies/lerobot_policy_uav",
]


def imported_modules(path: Path) -> set[str]:
    """Every absolute module name a file imports (``import a.b`` and ``from a.b import c``)."""
    modules: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            modules.add(node.module)
            modules.update(f"{node.module}.{alias.name}" for alias in node.names)
    return modules


def is_lab(module: str) -> bool:
    return module == "lab" or module.startswith("lab.")


def test_nothing_in_the_library_or_the_plugins_imports_the_lab() -> None:
    files = [f for root in LIBRARY for f in sorted(root.rglob("*.py"))]
    assert len(files) > 50  # the whole library was read, not an empty glob
    offenders = {
        str(f.relative_to(REPO)): sorted(m for m in imported_modules(f) if is_lab(m)) for f in files
    }
    assert {f: m for f, m in offenders.items() if m} == {}


def test_the_lab_holds_the_experiment_drivers_and_imports_the_library() -> None:
    lab = {f.stem: imported_modules(f) for f in (REPO / "lab").glob("*.py")}
    for driver in (
        "reproduce",
        "report",
        "shield_sweep",
        "paired",
        "sweep_shield",
        "compare_evals",
    ):
        assert driver in lab
    assert "lab.shield_sweep" in lab["reproduce"]
    assert any(m.startswith("uav_lerobot.") for m in lab["reproduce"])
    library_names = {f.stem for root in LIBRARY for f in root.rglob("*.py")}
    assert not library_names & {"reproduce", "shield_sweep", "paired", "sweep_shield"}


def test_the_checker_sees_both_import_forms(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import lab.paired\nfrom lab import reproduce\nfrom .lab import x\nimport labx\n"
    )
    assert sorted(m for m in imported_modules(probe) if is_lab(m)) == [
        "lab",
        "lab.paired",
        "lab.reproduce",
    ]
