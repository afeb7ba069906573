"""Where the new packages sit: ``control`` right after ``mission`` (pure; it may import geo,
geometry, timing and mission, nothing above), ``sim`` after ``control`` (pure as well), and no
lower stage imports either. (tests/test_architecture.py does not know these two packages yet.)"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "clotho_mission"
BELOW_CONTROL = ("errors", "scenario.model", "geo", "geometry", "planning", "timing", "mission")
ALLOWED = {
    "control": BELOW_CONTROL + ("control",),
    "sim": BELOW_CONTROL + ("control", "sim"),
}
LOWER = ("scenario", "geo", "geometry", "planning", "timing", "mission", "errors.py")
IMPURE = {"socket", "subprocess", "matplotlib", "yaml", "threading", "rich", "time", "os", "io"}


def imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def files(package: str):
    return sorted((PACKAGE / package).rglob("*.py"))


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_new_packages_import_only_lower_stages_and_stay_pure(package):
    assert files(package), package
    for path in files(package):
        for name in imports(path):
            if name.startswith("clotho_mission."):
                inner = name.removeprefix("clotho_mission.")
                assert inner.startswith(ALLOWED[package]), f"{path.name} imports {name}"
            else:
                assert name.split(".")[0] not in IMPURE, f"{path.name} imports {name}"
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id not in ("print", "open", "input"), (
                    f"{path.name}: {node.func.id}()"
                )


def test_no_lower_stage_imports_control_or_sim():
    for entry in LOWER:
        target = PACKAGE / entry
        paths = [target] if target.is_file() else sorted(target.rglob("*.py"))
        for path in paths:
            for name in imports(path):
                assert not name.startswith(("clotho_mission.control", "clotho_mission.sim")), (
                    f"{path.relative_to(PACKAGE)} imports {name}"
                )
