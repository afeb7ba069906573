"""The pipeline's direction: lower stages never import higher ones, and the core stays pure.

geo -> scenario.model -> geometry -> planning -> timing -> mission -> edges (formats, mavlink,
scenario.loader, report) -> fleet -> pipeline -> faces (bench, daemon, cli). geo (the ENU frame)
is a library that knows nothing of scenarios; scenario.model is the vocabulary the core shares.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "clotho_mission"

LEVELS = {
    "errors": 0,
    "geo": 1,
    "scenario.model": 2,
    "geometry": 3,
    "synthetic": 3.5,  # seeded synthetic fleets (pure): scenario.model values from a seed
    "planning": 4,
    "timing": 5,
    "mission": 6,
    "flight": 6,  # models of how the autopilot flies a mission (pure, needs nothing of mission)
    "safety": 6.5,  # whole-flight occupancy and separation: reads missions
    "control": 6.6,  # closed-loop time-keeping core: progress, speed law, fleet clock (pure)
    "sim": 6.7,  # the simulated fixed-wing vehicle (pure, vectorised); may use control
    "robustness": 6.8,  # Monte-Carlo error draws, vectorised fleet flights, statistics (pure)
    "formats": 7,
    "mavlink": 7,
    "scenario": 7,  # scenario.loader and the rest of the package: the file edge
    "report": 7,
    "fleet": 8,
    "engine": 8,  # where the robustness runs fly: local processes or a Dask cluster
    "forked": 8.5,  # a pure computation in a forked child (the plan command's idle core)
    "fleet_paths": 9,  # the pipeline's first stage, importable without the rest (plan's head start)
    "pipeline": 9,
    "bench": 10,
    "daemon": 10,
    "cli": 11,
}
CORE = {
    "scenario.model", "synthetic", "geo", "geometry", "planning", "timing", "mission", "flight", "safety",
    "control", "sim", "robustness",
}  # fmt: skip
IMPURE_MODULES = {"socket", "subprocess", "matplotlib", "yaml", "threading", "rich"}


def _unit(module: str) -> str:
    """The layer a dotted module name (below clotho_mission) belongs to."""
    if module.startswith("scenario.model"):
        return "scenario.model"
    head = module.split(".")[0]
    return head if head in LEVELS else "__init__"


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        name = ".".join(parts)
        if name and name not in ("__main__",):
            yield name, path


def _imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
            for alias in node.names:
                yield f"{node.module}.{alias.name}"


MODULES = list(_modules())


@pytest.mark.parametrize(("name", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_module_imports_only_its_own_or_lower_stages(name, path):
    own = _unit(name)
    assert own != "__init__", f"{name} belongs to no stage: give its package a level in LEVELS"
    for imported in _imports(path):
        if not imported.startswith("clotho_mission."):
            continue
        target = _unit(imported.removeprefix("clotho_mission."))
        if target in ("__init__", own):
            continue
        assert LEVELS[target] <= LEVELS[own], f"{name} (stage {own}) imports higher {imported}"
        if own in CORE:
            assert LEVELS[target] < LEVELS[own] or target == own, f"{name} imports {imported}"


@pytest.mark.parametrize(("name", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_core_is_pure(name, path):
    if _unit(name) not in CORE:
        return
    for imported in _imports(path):
        assert imported.split(".")[0] not in IMPURE_MODULES, f"{name} imports {imported}"
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id not in ("print", "open", "input"), f"{name} calls {node.func.id}()"


PACKAGES = sorted(p.parent for p in PACKAGE.rglob("__init__.py"))


@pytest.mark.parametrize("package", PACKAGES, ids=[p.name for p in PACKAGES])
def test_every_package_says_what_it_is_for(package):
    doc = ast.get_docstring(ast.parse((package / "__init__.py").read_text(encoding="utf-8")))
    assert doc and doc.splitlines()[0].strip(), f"{package.name}/__init__.py has no docstring"


@pytest.mark.parametrize(("name", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_no_module_is_over_500_lines(name, path):
    """Small modules with one purpose (the project's style rule): none of src/ over 500 lines."""
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= 500, f"{name}: {lines} lines; split it by purpose"
