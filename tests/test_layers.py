"""The library's import direction, as tiers of independent siblings.

A module imports only from its own subpackage and from the tiers below its own;
siblings (subpackages of one tier) never import each other. Nothing in the library
imports the stage scripts or the tests, and the stage scripts import the library's
public names from its subpackages (``from cagetrack.capture import load_capture``),
not from their modules.
"""

import ast
import importlib
import subprocess
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "cagetrack"
# Top first. The package itself (cagetrack: __version__) is below every tier.
TIERS = [
    ["cli"],
    ["report", "export", "track", "synth"],
    ["fit", "score", "cage", "rig"],
    ["capture", "coords"],
    ["settings", "resources"],
    ["io", "geom"],
    ["errors"],
]
TIER = {part: len(TIERS) - i for i, parts in enumerate(TIERS) for part in parts}
# Stage scripts still importing modules of a subpackage (to be moved to its names).
def part_of(module: str) -> str | None:
    """The subpackage (or top-level module) of ``cagetrack.<part>...``; None for the
    package itself."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def tier_of(module: str) -> int:
    """Tier of a library module, 0 for the package itself (raises KeyError for a part
    outside TIERS)."""
    part = part_of(module)
    return 0 if part is None else TIER[part]


def library_modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        yield ".".join(p for p in rel.parts if p != "__init__"), path


def imports(path: Path):
    """Every module an import statement of the file names, functions' bodies included
    (``from cagetrack import io`` names cagetrack.io)."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module
            if node.module == "cagetrack":
                yield from (f"cagetrack.{a.name}" for a in node.names if a.name in TIER)


def import_problem(module: str, name: str) -> str | None:
    """Why ``module`` may not import ``name``, or None when it may."""
    if name.split(".")[0] in ("stages", "tests"):
        return f"{module} imports {name}"
    if name.split(".")[0] != "cagetrack":
        return None
    own, other = part_of(module), part_of(name)
    if other is None or other == own:
        return None
    if TIER[other] == TIER.get(own):
        return f"{module} imports its sibling {name} (tier {TIERS[-TIER[own]]})"
    if TIER[other] > tier_of(module):
        return f"{module} imports {name}, a tier above it"
    return None


def test_every_module_is_in_a_tier():
    for module, _ in library_modules():
        tier_of(module)   # raises KeyError for a subpackage outside TIERS


@pytest.mark.parametrize("module,path", list(library_modules()), ids=lambda x: str(x))
def test_imports_go_down(module, path):
    problems = [p for p in (import_problem(module, n) for n in imports(path)) if p]
    assert not problems, "; ".join(problems)


def test_the_checker_sees_an_upward_and_a_sibling_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from cagetrack.report.page import render_report\n"
                   "from cagetrack import score\n")
    assert {"cagetrack.report.page", "cagetrack.score"} <= set(imports(bad))
    assert "a tier above" in import_problem("cagetrack.geom.mesh", "cagetrack.report.page")
    assert "sibling" in import_problem("cagetrack.fit.solver", "cagetrack.score")
    assert "sibling" in import_problem("cagetrack.io.meshio", "cagetrack.geom.kdtree")
    assert import_problem("cagetrack.fit.solver", "cagetrack.fit.weight") is None
    assert import_problem("cagetrack.fit.solver", "cagetrack.coords.deform") is None
    assert import_problem("cagetrack.geom.mesh", "stages.fit") is not None


def stage_scripts():
    return sorted((ROOT / "stages").glob("*.py"))


def deep_imports(path: Path) -> list[str]:
    """The library modules below a subpackage that a stage script imports."""
    return [name for name in imports(path)
            if name.startswith("cagetrack.") and len(name.split(".")) > 2]


@pytest.mark.parametrize("path", stage_scripts(), ids=lambda p: p.name)
def test_stages_import_subpackages_not_their_modules(path):
    assert deep_imports(path) == []


def test_the_stage_checker_sees_a_deep_import(tmp_path):
    bad = tmp_path / "stage.py"
    bad.write_text("from cagetrack.capture import load_capture\n"
                   "from cagetrack.capture.folder import MANIFEST\n")
    assert deep_imports(bad) == ["cagetrack.capture.folder"]


@pytest.mark.parametrize("init", sorted(PACKAGE.glob("*/__init__.py")),
                         ids=lambda p: p.parent.name)
def test_each_subpackage_declares_its_public_names(init):
    package = f"cagetrack.{init.parent.name}"
    module = importlib.import_module(package)
    assert module.__all__, f"{package} declares no __all__"
    # Every module of the subpackage imported first: none may shadow a public name.
    for path in sorted(init.parent.glob("*.py")):
        if path.stem != "__init__":
            importlib.import_module(f"{package}.{path.stem}")
    for name in module.__all__:
        value = getattr(module, name)
        assert not isinstance(value, types.ModuleType), f"{package}.{name} is a module"
        if isinstance(value, (type, types.FunctionType)):     # defined in the subpackage
            assert value.__module__.startswith(package + "."), f"{package}.{name}"
    assert set(module.__all__) <= set(dir(module))
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        module.no_such_name  # noqa: B018


def test_importing_a_subpackage_imports_none_of_its_modules():
    code = ("import sys, cagetrack.capture, cagetrack.fit, cagetrack.report; "
            "print(sorted(m for m in sys.modules if m.count('.') > 1 "
            "and m.startswith('cagetrack.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout
    assert out.strip() == "[]"
